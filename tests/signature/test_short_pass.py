"""The fits-and-invariants pass of short uniform-time describe() calls
(signature/estimation/short_pass.py, short_kernel.py): the compiled kernel and the numpy pass give
the same bits (so does describe() in both short-kernel modes, on test curves and real signs);
against the general path (polyfit.fit_columns, fit_at) the same weights to rounding and the same
invariant formulas (the same bits from the same derivatives); κ, τ against the curves' analytic
values; the lengths served; and the numpy pass books its share for the ski-rental rule."""

from __future__ import annotations

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature import curves
from trajsig.signature.estimation import describe as D
from trajsig.signature.estimation import short_kernel, short_pass, short_path
from trajsig.signature.estimation.polyfit import fit_columns, invariants, uniform_column_weights
from trajsig.signature.trajectory import Trajectory

AUSLAN = SHARED_DATA / "trajectories" / "auslan_powerglove"

CURVES = {
    "helix": lambda n: curves.helix(n=n),
    "trefoil": lambda n: curves.trefoil(n=n),
    "viviani": lambda n: curves.viviani(n=n),
}
CHANNELS = ("kappa", "kappa_s", "tau", "tau_s", "speed")


def _same_bits(a: np.ndarray, b: np.ndarray, what: str = "") -> None:
    """``a`` and ``b`` hold the same float64 bits (the sign of a zero and NaNs included)."""
    x, y = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
    assert x.shape == y.shape, what
    bad = np.flatnonzero(x.view(np.uint64) != y.view(np.uint64))
    assert bad.size == 0, f"{what}: {bad.size} values differ, first at {bad[:5]}"


def _noisy(name: str, n: int, rel: float, seed: int = 3) -> tuple[curves.CurveTruth, np.ndarray]:
    c = CURVES[name](n)
    ext = float(np.linalg.norm(np.ptp(c.xyz, axis=0)))
    return c, c.xyz + np.random.default_rng(seed).normal(0.0, rel * ext, c.xyz.shape)


def _args(t: np.ndarray, xyz: np.ndarray) -> tuple:
    """The arguments describe() passes to _fits_invariants for (t, xyz)."""
    seen = {}
    real = D._fits_invariants

    def spy(*a):
        seen["a"] = a
        return real(*a)

    D._fits_invariants = spy
    try:
        with short_path.using("numpy"):
            D.describe(Trajectory(t, xyz))
    finally:
        D._fits_invariants = real
    return seen["a"]


@pytest.mark.parametrize(("name", "n", "rel"), [("helix", 200, 1e-3), ("trefoil", 100, 1e-4),
                                                ("viviani", 40, 1e-3), ("helix", 500, 0.0)])
def test_compiled_pass_is_the_numpy_pass_bit_for_bit_and_the_general_path_to_rounding(
        name: str, n: int, rel: float) -> None:
    c, xyz = _noisy(name, n, rel)
    t, _, specs, separate_tau, curv_edge, m2, _ = _args(c.t, xyz)
    inp = short_pass._inputs(t, xyz, specs, separate_tau, curv_edge, m2)
    assert inp is not None
    got = short_pass._compiled_pass(inp)
    assert short_kernel.short_fits_kernel.is_compiled
    want = short_pass._numpy_pass(inp)
    _same_bits(got[0], want[0], "fits")
    for ch in (*CHANNELS, "binormal_norm", "frames"):
        _same_bits(getattr(got[1], ch), getattr(want[1], ch), ch)
    if curv_edge[0]:
        np.testing.assert_array_equal(got[2], want[2])
        _same_bits(got[3], want[3], "edge r″")
    else:
        assert got[2] is got[3] is want[2] is want[3] is None
    # the general path (polyfit.fit_columns: BLAS over zero-padded taps; the edge refit against the
    # real times): the same weights, other summation orders. Fits within 16 eps of Σ|w|·|x| per
    # sample and column (positions relative to the first sample)
    cols0, inv0, at0, d20 = D._fits_invariants(t, xyz, specs, separate_tau, curv_edge, m2, False)
    cols, inv = got[0], got[1]
    dt = (t[-1] - t[0]) / (t.size - 1)
    w = uniform_column_weights(tuple(specs), t.size, dt, np.arange(t.size))
    bound = 16 * np.finfo(float).eps * np.abs(w).sum(axis=2) * np.max(np.abs(xyz - xyz[0]))
    err = np.max(np.abs(cols - cols0), axis=2)
    assert np.all(err <= bound)
    assert np.max(err) > 0.0  # not the same sums
    if curv_edge[0]:
        assert np.array_equal(got[2], at0) and at0.size == 2 * m2
        assert np.max(np.abs(got[3] - d20)) <= 1e-10 * np.max(np.abs(d20))
    truth = {ch: getattr(c, ch) for ch in CHANNELS} | {"binormal_norm": c.kappa * c.speed**3}
    for ch in (*CHANNELS, "binormal_norm"):
        _close(getattr(inv, ch), getattr(inv0, ch), truth[ch], float(np.max(np.abs(inv0.kappa))), ch)


def test_pass_invariants_are_polyfits_formulas_bit_for_bit() -> None:
    """From the pass's own derivatives, polyfit.invariants gives the same bits (the curvature edge
    samples with their edge r″ and the main fit's frame; τ from its own r‴ column)."""
    c, xyz = _noisy("helix", 200, 1e-3)
    t, _, specs, separate_tau, curv_edge, m2, _ = _args(c.t, xyz)
    assert separate_tau and curv_edge[0]
    cols, inv, at, d2 = short_pass._compiled_pass(short_pass._inputs(t, xyz, specs, separate_tau,
                                                                     curv_edge, m2))
    d = np.array(cols[:, :5])
    want = invariants(d)
    tau = np.einsum("ij,ij->i", want.frames[:, :, 2], cols[:, 5]) / want.binormal_norm
    inner = np.ones(t.size, dtype=bool)
    inner[at] = False
    de = d[at].copy()
    de[:, 2] = d2
    we = invariants(de)
    tau_e = np.einsum("ij,ij->i", we.frames[:, :, 2], cols[at, 5]) / we.binormal_norm
    for got, exp in ((inv.kappa[at], we.kappa), (inv.kappa_s[at], we.kappa_s), (inv.tau[at], tau_e),
                     (inv.tau_s[at], we.tau_s), (inv.binormal_norm[at], we.binormal_norm)):
        _same_bits(got, exp)
    _same_bits(inv.frames, want.frames)  # the main fit's frame everywhere
    for got, exp in ((inv.kappa, want.kappa), (inv.kappa_s, want.kappa_s), (inv.tau, tau),
                     (inv.tau_s, want.tau_s), (inv.binormal_norm, want.binormal_norm)):
        _same_bits(got[inner], exp[inner])
    _same_bits(inv.speed, want.speed)


def _close(got: np.ndarray, want: np.ndarray, truth: np.ndarray, kappa: float, ch: str) -> None:
    """``got`` is ``want`` to rounding: the same NaNs, and within 1e-9 of the channel's scale (κ_s,
    τ_s: at least κ², which a helix's zero κ_s, τ_s cannot give) or 10 % of ``want``'s own largest
    error against ``truth`` (noise-free input takes windows of least noise gain, short and of high
    degree, whose rounding the higher orders amplify: still far below that error)."""
    assert np.array_equal(np.isnan(got), np.isnan(want)), ch
    ok = np.isfinite(want)
    scale = max(float(np.max(np.abs(want[ok]))), kappa**2 if ch.endswith("_s") else 0.0)
    bound = max(1e-9 * scale, 0.1 * float(np.max(np.abs(want[ok] - truth[ok]))))
    assert np.max(np.abs(got[ok] - want[ok])) <= bound, ch


@pytest.mark.parametrize(("name", "n", "rel", "tol"), [("helix", 200, 1e-3, (0.01, 0.07)),
                                                       ("trefoil", 150, 1e-4, (0.015, 0.2)),
                                                       ("helix", 60, 0.0, (1e-6, 1e-4))])
def test_describe_is_the_same_in_both_modes_and_meets_the_truth(name: str, n: int, rel: float,
                                                                 tol: tuple[float, float]) -> None:
    """Whole describe() calls give the same bits in both short-kernel modes, and κ, τ within ``tol``
    (relative RMS over the interior) of the curve's analytic values."""
    c, xyz = _noisy(name, n, rel)
    tr = Trajectory(c.t, xyz)
    with short_path.using("numpy"):
        a = D.describe(tr)
    with short_path.using("compiled"):
        b = D.describe(tr)
    assert a.params == b.params
    for flag in a.flags:
        np.testing.assert_array_equal(a.flags[flag], b.flags[flag])
    for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed", "kappa_se", "kappa_s_se", "tau_se", "tau_s_se",
               "speed_se", "start", "frame"):
        _same_bits(getattr(a, ch), getattr(b, ch), ch)
    inner = ~b.flags["edge"]
    for got, truth, bound in ((b.kappa, c.kappa, tol[0]), (b.tau, c.tau, tol[1])):
        ok = inner & np.isfinite(got)
        assert ok.sum() > 0.3 * n
        err = np.sqrt(np.mean((got[ok] - truth[ok]) ** 2)) / np.sqrt(np.mean(truth[ok] ** 2))
        assert err <= bound


@pytest.mark.skipif(not AUSLAN.is_dir(), reason="needs ../shared/data")
def test_real_signs_give_the_same_bits_in_both_modes() -> None:
    """Auslan recordings (UCI, Kadous; 54–90 samples), among them signs whose τ is an exact zero
    at some samples (its sign, +0, as numpy's einsum gives it): the same bits in both modes."""
    from trajsig.importers import read_auslan_sign

    for sign in ("adam1/why1.sign", "andrew2/take0.sign", "john1/pen0.sign", "andrew2/draw4.sign"):
        tr = read_auslan_sign(AUSLAN / sign)
        with short_path.using("numpy"):
            a = D.describe(tr)
        with short_path.using("compiled"):
            b = D.describe(tr)
        assert a.params == b.params
        for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed", "kappa_se", "tau_se", "frame"):
            _same_bits(getattr(a, ch), getattr(b, ch), f"{sign} {ch}")


def test_served_lengths() -> None:
    """A trajectory no longer than its widest window table (2R+1 samples) or longer than
    short_pass.MAX_SAMPLES is not served here (describe() then runs polyfit.fit_columns); one
    sample more than the table is, with fit_columns's fits to rounding."""
    c, xyz = _noisy("helix", 41, 1e-3)
    specs = [(10, 6, 0, 20, 6), (10, 6, 1), (10, 6, 2), (10, 6, 3), (10, 6, 4)]
    assert short_pass.fits_and_invariants(c.t, xyz, specs, False, (0, 0), 10) is None
    c, xyz = _noisy("helix", 42, 1e-3)
    cols, _, _, _ = short_pass.fits_and_invariants(c.t, xyz, specs, False, (0, 0), 10)
    want = fit_columns(c.t, xyz, specs)
    assert np.max(np.abs(cols - want) / np.max(np.abs(want), axis=0)) <= 1e-12
    n = short_pass.MAX_SAMPLES
    for length, served in ((n, True), (n + 1, False)):
        c, xyz = _noisy("helix", length, 1e-3)
        assert (short_pass.fits_and_invariants(c.t, xyz, specs, False, (0, 0), 10) is not None) == served


def test_numpy_stage_books_its_share() -> None:
    """The numpy fits-and-invariants stage of an automatic uniform call books
    short_pass.SAVED_FRACTION of its time; fixed windows, non-uniform times and calls below
    short_path.MIN_SAMPLES book nothing."""
    short_path.reset()
    try:
        short_path.charge(1.0, 200, share=short_pass.SAVED_FRACTION)
        assert short_path._state["saved"] == pytest.approx(short_pass.SAVED_FRACTION)
        short_path.charge(1.0, short_path.MIN_SAMPLES - 1, share=short_pass.SAVED_FRACTION)
        assert short_path._state["saved"] == pytest.approx(short_pass.SAVED_FRACTION)
        c, xyz = _noisy("helix", 120, 1e-3)
        t, _, specs, separate_tau, curv_edge, m2, _ = _args(c.t, xyz)
        with short_path.using("numpy"):
            before = short_path._state["saved"]
            D._fits_invariants(t, xyz, specs, separate_tau, curv_edge, m2, False)
            assert short_path._state["saved"] == before
            D._fits_invariants(t, xyz, specs, separate_tau, curv_edge, m2, True)
            assert short_path._state["saved"] > before
    finally:
        short_path.reset()

