"""τ's standard error with its own fits per sample (signature.estimation.tau_fits)."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation.bias_term import TAU_BIAS_MARGIN
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.estimation.tau_fits import TauFits
from trajsig.signature.estimation.uncertainty import standard_errors

BASE = [(6, 6, 1, 4, 5), (8, 6, 2, 5, 5), (9, 6, 3, 6, 6), (10, 6, 4, 6, 6)]
R3 = ((7, 6, 3, 5, 6), (12, 6, 3, 7, 6))  # two candidate r‴ fits of τ
PLANE = (20, 6, 2, 6, 6)  # τ's own r″ for its plane


def _curve(jitter: bool, n: int = 160) -> tuple[np.ndarray, np.ndarray, float]:
    c = curves.conical_helix(n=n, beta=0.4)
    t, xyz = c.t, c.xyz
    if jitter:  # positions of the same curve at jittered times: resample by the fit of the truth
        rng = np.random.default_rng(5)
        t = t + rng.uniform(-0.2, 0.2, n) * float(np.median(np.diff(t)))
        xyz = np.column_stack([np.interp(t, c.t, xyz[:, k]) for k in range(3)])
    return t, xyz, 5e-4 * extent(xyz)


def _columns(t: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(N, 7, 3): r′, r″, r‴, r⁗ of BASE, the two candidate r‴ of R3, τ's own r″ (PLANE)."""
    return fit_columns(t, xyz, [*BASE, *R3, PLANE])


def _se(t, xyz, cols, sigma, pick=None, plane=False, bias_factor=1.0):
    """standard_errors with τ's fits picked per sample (``pick`` None: the base τ column R3[0]),
    its plane from PLANE when ``plane``."""
    d = [cols[:, 0], cols[:, 1], cols[:, 2], cols[:, 3]]
    planes = [np.cross(cols[:, 0], d2) for d2 in (cols[:, 1], cols[:, 6] if plane else cols[:, 1])]
    b_k, b_t = (c / np.linalg.norm(c, axis=1)[:, None] for c in planes)
    cn = np.linalg.norm(planes[1], axis=1)
    bias = [(0, np.cross(b_k, cols[:, 0]) / np.linalg.norm(cols[:, 0], axis=1)[:, None],
             np.sum(cols[:, 0] ** 2, axis=1), BASE[1], 0.0),
            (2, b_t, cn, R3[0], TAU_BIAS_MARGIN)]
    if pick is None:
        return standard_errors(t, xyz, [*d, cols[:, 4]], [*BASE, R3[0]], bias, sigma, bias_factor, step=1)
    fits = TauFits(R3, pick, PLANE if plane else None, cols[:, 6] if plane else None)
    d3 = np.where((pick == 1)[:, None], cols[:, 5], cols[:, 4])
    return standard_errors(t, xyz, [*d, d3], [*BASE, R3[0]], bias, sigma, bias_factor, step=1, tau=fits)


@pytest.mark.parametrize("jitter", [False, True])
def test_one_candidate_is_the_plain_standard_errors(jitter: bool) -> None:
    """Every sample picking the base τ fit, κ's plane: exactly the standard errors without TauFits."""
    t, xyz, sigma = _curve(jitter)
    xyz = xyz + np.random.default_rng(1).normal(0.0, sigma, xyz.shape)
    cols = _columns(t, xyz)
    plain = _se(t, xyz, cols, sigma)
    got = _se(t, xyz, cols, sigma, pick=np.zeros(t.size, np.int64))
    np.testing.assert_allclose(got, plain, rtol=1e-12, atol=0)


@pytest.mark.parametrize("jitter", [False, True])
def test_picked_fits_are_the_candidates_standard_errors(jitter: bool) -> None:
    """Samples alternating between two r‴ fits in runs, with τ's own plane: τ's standard error at
    each sample is that of the candidate it picked (bias term included), the other channels are
    untouched."""
    t, xyz, sigma = _curve(jitter)
    xyz = xyz + np.random.default_rng(2).normal(0.0, sigma, xyz.shape)
    cols = _columns(t, xyz)
    pick = (np.arange(t.size) // 23 % 2).astype(np.int64)
    mixed = _se(t, xyz, cols, sigma, pick=pick, plane=True)
    for k in (0, 1):
        alone = _se(t, xyz, cols, sigma, pick=np.full(t.size, k, np.int64), plane=True)
        np.testing.assert_allclose(mixed[pick == k, 2], alone[pick == k, 2], rtol=1e-12)
    plain = _se(t, xyz, cols, sigma)
    np.testing.assert_array_equal(mixed[:, [0, 1, 3, 4]], plain[:, [0, 1, 3, 4]])
    own = _se(t, xyz, cols, sigma, pick=pick)  # κ's plane: a different τ standard error
    assert np.median(np.abs(own[:, 2] / mixed[:, 2] - 1.0)) > 0.02


def test_picked_fits_match_monte_carlo() -> None:
    """Known σ, delta method alone (no bias term): τ from per-sample picked r‴ fits and its own
    r″ plane has the Monte Carlo spread its standard error says, within 12 % in median and 25 %
    everywhere in the interior (300 draws: sampling error of a std ≈ 4 %)."""
    t, xyz, sigma = _curve(False, n=140)
    pick = (np.arange(t.size) // 17 % 2).astype(np.int64)
    se = _se(t, xyz, _columns(t, xyz), sigma, pick=pick, plane=True, bias_factor=0.0)[:, 2]
    rng = np.random.default_rng(7)
    taus = []
    for _ in range(300):
        cols = _columns(t, xyz + rng.normal(0.0, sigma, xyz.shape))
        c = np.cross(cols[:, 0], cols[:, 6])
        d3 = np.where((pick == 1)[:, None], cols[:, 5], cols[:, 4])
        taus.append(np.sum(c * d3, axis=1) / np.sum(c * c, axis=1))
    spread = np.std(np.array(taus), axis=0)
    ratio = (se / spread)[20:-20]
    assert abs(np.median(ratio) - 1.0) < 0.12, np.median(ratio)
    assert np.all(np.abs(ratio - 1.0) < 0.25), ratio
    # the check has teeth: ignoring the picks (every sample the first candidate's Gram matrix)
    # fails it, and where κ's plane instead of τ's own would change the standard error by more
    # than 10 %, Monte Carlo sides with τ's own
    cols0 = _columns(t, xyz)
    ignored = _se(t, xyz, cols0, sigma, pick=np.zeros(t.size, np.int64), plane=True, bias_factor=0.0)[:, 2]
    assert np.max(np.abs(ignored / spread - 1.0)[20:-20]) > 0.25
    kappa_plane = _se(t, xyz, cols0, sigma, pick=pick, bias_factor=0.0)[:, 2]
    apart = np.abs(kappa_plane / se - 1.0) > 0.1
    apart[:20] = apart[-20:] = False
    assert apart.sum() >= 5
    err_own, err_kappa = (np.mean(np.abs(x / spread - 1.0)[apart]) for x in (se, kappa_plane))
    assert err_own < 0.5 * err_kappa, (err_own, err_kappa)


@pytest.mark.parametrize("kw, msg", [
    ({"pick": np.array([0, 2])}, "index"),
    ({"pick": np.array([0.0, 1.0])}, "integer"),
    ({"r3_specs": ((7, 6, 2), (9, 6, 3))}, "j = 3"),
    ({"plane_spec": PLANE}, "together"),
    ({"plane_spec": (11, 6, 3), "plane_d2": np.zeros((2, 3))}, "j = 2"),
    ({"plane_spec": PLANE, "plane_d2": np.zeros((3, 3))}, "(2, 3)"),
])
def test_bad_tau_fits_are_refused(kw: dict, msg: str) -> None:
    args = {"r3_specs": R3, "pick": np.array([0, 1]), **kw}
    with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        TauFits(**args)
