"""Per-sample standard errors: the linear weights, the delta method against Monte Carlo, I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.estimation.uncertainty import column_weights, invariant_se
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import SE_CHANNELS
from trajsig.signature.trajectory import Trajectory

SPECS = [(5, 6, 1, 3, 4), (7, 6, 2, 4, 5), (4, 5, 3), (6, 7, 4, 2, 4), (9, 6, 3, 5, 6)]


@pytest.mark.parametrize("uniform", [True, False])
def test_column_weights_reproduce_fit_columns(uniform: bool) -> None:
    rng = np.random.default_rng(0)
    n = 60
    t = np.arange(n) * 0.01
    if not uniform:
        t = t + rng.uniform(-0.003, 0.003, n)
    x = rng.normal(size=(n, 3))
    cols = fit_columns(t, x, SPECS)
    start, w = column_weights(t, SPECS, np.arange(n))
    xw = np.stack([x[s:s + w.shape[2]] for s in start])
    rec = np.einsum("bkl,blc->bkc", w, xw)
    np.testing.assert_allclose(rec, cols, rtol=0, atol=1e-12 * np.abs(cols).max())


def _derivs(c: curves.CurveTruth) -> np.ndarray:
    """Exact r′..r⁗ (N, 5, 3) in time from the Frenet apparatus of the analytic curve (for the
    kernel's gradients: finite differences of the exact invariants)."""
    return fit_columns(c.t, c.xyz, [(8, 8, j) for j in range(1, 5)] + [(8, 8, 3)])


def test_gradients_match_finite_differences() -> None:
    """The analytic gradients: σ·|∇f| for a unit Gram on one column equals the finite-difference
    gradient norm of the invariant formulas (signature.curves._invariants)."""
    from trajsig.signature.curves import _invariants
    from trajsig.signature.estimation.uncertainty import _se_kernel

    c = curves.trefoil(n=60, beta=0.5)
    d = np.ascontiguousarray(_derivs(c))
    rows = np.arange(8, 52, 7)
    for col in range(4):
        gram = np.zeros((1, 5, 5))
        gram[0, col, col] = 1.0
        if col == 2:  # r‴ enters κ_s, τ_s through column 2 and τ through column 4
            gram[0, 4, 4] = gram[0, 2, 4] = gram[0, 4, 2] = 1.0
        out = np.empty((d.shape[0], 5))
        _se_kernel(d, gram, np.zeros(d.shape[0], dtype=np.int64), 1.0, out)
        for i in rows:
            g = np.zeros((4, 3))
            for ax in range(3):
                h = 1e-6 * np.linalg.norm(d[i, col])
                vals = []
                for sgn in (1.0, -1.0):
                    dd = d[i, :4].copy()
                    dd[col, ax] += sgn * h
                    vals.append(np.array(_invariants(*[dd[k][None] for k in range(4)])[:4]).ravel())
                g[:, ax] = (vals[0] - vals[1]) / (2 * h)
            np.testing.assert_allclose(out[i, :4], np.linalg.norm(g, axis=1), rtol=1e-4)


def test_standard_errors_match_monte_carlo() -> None:
    """Fixed window and known σ: the interior standard errors equal the Monte Carlo spread of
    the estimates to within 12 % (200 draws: sampling error of a std ≈ 5 %)."""
    c = curves.conical_helix(n=120, beta=0.4)
    sigma = 5e-4 * extent(c.xyz)
    rng = np.random.default_rng(3)
    kw = {"noise": sigma, "window": 31, "degree": 6}
    vals, ses = [], []
    for _ in range(200):
        s = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)), **kw)
        vals.append(np.stack([s.kappa, s.kappa_s, s.tau, s.tau_s, s.speed]))
        ses.append(np.stack([getattr(s, n) for n in SE_CHANNELS]))
    ratio = np.median(np.array(ses), axis=0) / np.std(np.array(vals), axis=0)
    inner = ratio[:, 16:-16]
    assert np.all(np.abs(np.median(inner, axis=1) - 1.0) < 0.06), np.median(inner, axis=1)
    assert np.all(np.abs(inner - 1.0) < 0.25)


def test_uniform_and_general_paths_agree() -> None:
    c = curves.helix(n=80)
    d = np.ascontiguousarray(_derivs(c))
    specs = [(8, 8, j) for j in range(1, 5)] + [(8, 8, 3)]
    a = invariant_se(c.t, d, specs, 1e-3)
    t2 = c.t.copy()
    t2[1:-1] += 1e-7 * np.sin(np.arange(1, len(t2) - 1))  # non-uniform: the per-window path
    b = invariant_se(t2, d, specs, 1e-3)
    np.testing.assert_allclose(a, b, rtol=1e-3)


@pytest.mark.parametrize("ext", ["csv", "npz"])
def test_standard_errors_round_trip(tmp_path: Path, ext: str) -> None:
    c = curves.viviani(n=100)
    rng = np.random.default_rng(0)
    sig = describe(Trajectory(c.t, c.xyz + rng.normal(0, 1e-3, c.xyz.shape)))
    for n in SE_CHANNELS:
        v = getattr(sig, n)
        assert v is not None and v.shape == (100,) and np.nanmin(v) > 0
    p = tmp_path / f"s.{ext}"
    save_signature(sig, p)
    back = load_signature(p)
    for n in SE_CHANNELS:
        np.testing.assert_array_equal(getattr(back, n), getattr(sig, n))
    if ext == "csv":
        header = p.read_text().splitlines()[0].split(",")
        assert header[:11] == ["t", "kappa", "kappa_s", "tau", "tau_s", "speed", *SE_CHANNELS]
    # the slice keeps them; a file without them still reads (None)
    assert len(sig.slice(10, 20).tau_se) == 10
    old = tmp_path / f"old.{ext}"
    save_signature(sig.replace(**{n: None for n in SE_CHANNELS}), old)
    assert load_signature(old).kappa_se is None and not load_signature(old).has_se
