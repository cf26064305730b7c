"""The compiled measured-edge table (window_edge_kernel) against the numpy one (window_edge.
edge_sq_numpy), the describe() results they lead to, and the ski-rental rule that picks between
them (short_path)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature import curves
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation import window_edge as WE
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.window_edge_kernel import edge_sq_compiled
from trajsig.signature.trajectory import Trajectory

AUSLAN = SHARED_DATA / "trajectories" / "auslan_powerglove"
FIELDS = ("kappa", "kappa_s", "tau", "tau_s", "speed", "frame", "kappa_se", "kappa_s_se", "tau_se",
          "tau_s_se", "speed_se")


def _ends(curve, n: int, noise: float) -> np.ndarray:
    c = curve(n=n)
    x = c.xyz + np.random.default_rng(n).normal(0.0, noise * extent(c.xyz), c.xyz.shape)
    x = x - x[0]
    return np.concatenate([x, x[::-1]], axis=1)


@pytest.mark.parametrize("n", [30, 60, 200])
@pytest.mark.parametrize("noise", [0.0, 1e-3])
@pytest.mark.parametrize("orders", [(0, 1, 2, 3, 4), (2, 3, 4)])
def test_compiled_edge_table_matches_numpy(n: int, noise: float, orders: tuple[int, ...]) -> None:
    ends = _ends(curves.trefoil, n, noise)
    kmax = min(40, max(3, (n - 1) // 4))
    cands = WE._edge_candidates(W._candidates(n, (4, 5, 6, 7, 8), None), kmax, n)
    tab = WE._edge_tables(cands, kmax)
    want = WE.edge_sq_numpy(ends, tab, kmax, orders)
    got = edge_sq_compiled(ends, tab, kmax, orders)
    assert got.shape == want.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))  # degrees above a window's
    scale = np.nanmax(want)
    assert np.nanmax(np.abs(got - want)) <= 1e-12 * scale


def _cases():
    rng = np.random.default_rng(5)
    for curve in (curves.helix, curves.viviani, curves.trefoil, curves.brief_curve):
        for n in (30, 100, 200):
            c = curve(n=n)
            for noise in (0.0, 1e-3):
                yield Trajectory(c.t, c.xyz + rng.normal(0.0, noise * extent(c.xyz), c.xyz.shape))
    if AUSLAN.is_dir():
        from trajsig.importers import read_auslan_sign

        for sign in ("andrew2/draw4.sign", "adam1/alive0.sign", "john1/cold0.sign"):
            yield read_auslan_sign(AUSLAN / sign)


def test_describe_identical_with_either_short_path() -> None:
    """Numpy and the compiled window choice (edge table and interior measurement): the choices are
    identical, so every channel and standard error is the same bits."""
    for tr in _cases():
        with short_path.using("numpy"):
            a, wa = describe(tr), W.choose_windows(tr.t, tr.xyz)
        with short_path.using("compiled"):
            b, wb = describe(tr), W.choose_windows(tr.t, tr.xyz)
        assert wa == wb
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_noise_free_choice_is_numpys() -> None:
    """On noise-free data the MSEs are rounding-sized: the compiled edge table moved this helix's
    edge choice (order 3 degree 7 -> 8 and a curvature edge fit) before numpy decided there
    (window_edge.NOISE_FREE_RTOL)."""
    c = curves.helix(n=400, turns=1.5, duration=6.0, beta=0.0)
    with short_path.using("numpy"):
        wa = W.choose_windows(c.t, c.xyz)
    with short_path.using("compiled"):
        wb = W.choose_windows(c.t, c.xyz)
    assert wa.sigma < 1e-12 * np.max(np.abs(c.xyz - c.xyz[0]))  # noise-free indeed
    assert wa == wb


class _Kernel:
    """A stand-in kernel: not compiled, with or without a cache index."""

    def __init__(self, cached: bool) -> None:
        self.cached = cached
        self.is_compiled = False

    def cache_index_exists(self) -> bool:
        return self.cached


@pytest.mark.parametrize("cached", [True, False])
def test_rule_switches_when_the_savings_reach_the_price(cached: bool) -> None:
    kernels = (_Kernel(cached),)
    price = (0.0 if "numba" in sys.modules else short_path.NUMBA_IMPORT_S) + (
        short_path.KERNEL_LOAD_S if cached else short_path.KERNEL_COMPILE_S)
    assert short_path.price_seconds(kernels) + short_path.import_seconds() == pytest.approx(price)
    short_path.reset()
    try:
        with short_path.using("auto"):
            call = 0.01  # s of numpy per call
            calls = 0
            while not short_path.use_compiled(kernels):
                short_path.charge(call)
                calls += 1
            # switches once the savings so far plus the next call's reach the price
            saved = short_path.SAVED_FRACTION * call
            assert price / saved - 1 <= calls <= price / saved  # (sums of floats: ± one call)
        with short_path.using("numpy"):
            assert not short_path.use_compiled(kernels)
        kernels[0].is_compiled = True
        with short_path.using("auto"):
            assert short_path.use_compiled(kernels)
    finally:
        short_path.reset()


def test_short_calls_book_their_share_and_the_shortest_run_numpy() -> None:
    """Window choices book the measured share (short_path.SAVED_SHARES), those shorter than
    short_path.MIN_SAMPLES nothing; below it auto runs numpy even when the kernels are compiled;
    a fixed mode still applies."""
    n0 = short_path.MIN_SAMPLES
    assert short_path.saved_share(n0 - 20) == short_path.saved_share(n0 - 1) == 0.0
    assert short_path.saved_share(n0) == short_path.saved_share(85) == short_path.SAVED_FRACTION
    assert short_path.saved_share(200) == short_path.saved_share(5000) == short_path.SAVED_FRACTION
    short_path.reset()
    try:
        with short_path.using("auto"):
            for _ in range(1000):
                short_path.charge(1.0, n0 - 1)  # 1000 s of the shortest window choices
            assert not short_path.use_compiled((_Kernel(True),), n0)
            short_path.charge(0.01, 100)
            assert short_path._state["saved"] == pytest.approx(short_path.SAVED_FRACTION * 0.01)
            done = _Kernel(True)
            done.is_compiled = True
            assert not short_path.use_compiled((done,), n0 - 1)
            assert short_path.use_compiled((done,), n0)
        with short_path.using("compiled"):
            assert short_path.use_compiled((_Kernel(True),), 7)
    finally:
        short_path.reset()


def test_price_drops_numba_import_once_something_imports_it(monkeypatch) -> None:
    """The price is re-evaluated for numba's import at every call: after the DTW search (say)
    imported numba, booked savings short of load + import but above the load switch."""
    kernels = (_Kernel(True),)
    monkeypatch.delitem(sys.modules, "numba", raising=False)
    short_path.reset()
    try:
        with short_path.using("auto"):
            # one call booked: its saving, plus the next call's (the same), = load + half the import
            short_path.charge((short_path.KERNEL_LOAD_S + 0.5 * short_path.NUMBA_IMPORT_S)
                              / short_path.SAVED_FRACTION / 2)
            assert not short_path.use_compiled(kernels)  # booked < load + import
            monkeypatch.setitem(sys.modules, "numba", object())
            assert short_path.use_compiled(kernels)  # booked > load alone
    finally:
        short_path.reset()


def test_mode_from_the_environment_and_bad_mode() -> None:
    code = "from trajsig.signature.estimation import short_path as s; print(s._state['mode'], s.mode())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, TRAJSIG_SHORT_KERNEL="numpy"))
    assert out.stdout.split() == ["numpy", "numpy"]
    with pytest.raises(ValueError, match="mode must be one of"):
        short_path.set_mode("fast")
    before = short_path.mode()
    with short_path.using("compiled"):
        assert short_path.mode() == "compiled"
        with short_path.using("numpy"):
            assert short_path.mode() == "numpy"
        assert short_path.mode() == "compiled"
    assert short_path.mode() == before


def test_fixed_mode_restores_the_mode_after_an_error() -> None:
    from trajsig.signature.lazy_jit import fixed_mode

    state = {"mode": "auto"}
    with pytest.raises(RuntimeError), fixed_mode(state, "compiled"):
        assert state["mode"] == "compiled"
        raise RuntimeError
    assert state["mode"] == "auto"
    with pytest.raises(ValueError, match="mode must be one of"), fixed_mode(state, "fast"):
        pass
    assert state["mode"] == "auto"


def test_near_tie_finds_ratios_at_the_scan_threshold() -> None:
    from trajsig.signature.estimation.ortho import TIE_RTOL, near_tie
    base = np.array([[2.0, 5.0], [3.0, 7.0], [np.nan, np.inf], [0.0, 9.0]])
    assert not near_tie(base)
    at = base.copy()
    at[1, 1] = 5.0 * (1.0 - TIE_RTOL) * (1.0 + 3e-12)  # a later value rounding apart from a flip
    assert near_tie(at)
    assert not near_tie(np.array([[1.0], [1.0 - 2 * TIE_RTOL]]))


def test_edge_choice_near_a_tie_takes_the_numpy_table(monkeypatch) -> None:
    """Where a choice is within rounding of first_best's tie threshold, _edge_choice decides from
    the numpy table, so a compiled table (equal to numpy's only to rounding) cannot change it;
    checked with a table far from numpy's, which changes the choice when it is not replaced."""
    n = 120
    c = curves.trefoil(n=n)
    x = c.xyz + np.random.default_rng(3).normal(0.0, 1e-3 * extent(c.xyz), c.xyz.shape)
    ms, cands = (9, 9, 11, 13, 15), W._candidates(n, (4, 5, 6, 7, 8), None)
    sigma = 1e-3 * extent(c.xyz)
    want = WE._edge_choice(x, 1.0, sigma, ms, cands)
    monkeypatch.setattr(WE, "edge_sq_table", lambda ends, tab, kmax, orders, compiled=False: np.zeros(
        (tab["m"].size, len(orders), kmax)))
    monkeypatch.setattr(WE, "near_tie", lambda mse: False)
    assert WE._edge_choice(x, 1.0, sigma, ms, cands) != want  # the fake table alone misleads
    monkeypatch.setattr(WE, "near_tie", lambda mse: True)
    assert WE._edge_choice(x, 1.0, sigma, ms, cands) == want
