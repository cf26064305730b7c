"""The compiled loops of the standard errors (delta_method._var_loop, se_grid._interpolate_rows)
against the numpy blocks they replace from their size on: the same operations, so the same bits,
on curves' derivative columns, degenerate samples and non-finite grid values (the compiled
delta method against finite differences of the invariant formulas: test_uncertainty's
test_gradients_match_finite_differences, on both paths)."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation import delta_method, se_grid, tau_smoothing_kernel
from trajsig.signature.estimation.polyfit import fit_columns


def _columns(seed: int, n: int) -> np.ndarray:
    """(n, 5, 3) derivative columns of a noisy trefoil with degenerate samples: r″ ∥ r′ (C = 0),
    r′ = 0 (v = 0), a NaN sample."""
    c = curves.trefoil(n=n, beta=0.5)
    xyz = c.xyz + np.random.default_rng(seed).normal(0.0, 1e-3, c.xyz.shape)
    d = fit_columns(c.t, xyz, [(6, 5, j) for j in range(1, 5)] + [(9, 5, 3)])
    d[::37, 1] = 2.0 * d[::37, 0]
    d[5::41, 0] = 0.0
    d[7] = np.nan
    return d


@pytest.mark.parametrize("per_sample", [False, True])
@pytest.mark.parametrize("same_tau", [False, True])
def test_compiled_delta_method_is_the_numpy_blocks(monkeypatch: pytest.MonkeyPatch, per_sample: bool,
                                                   same_tau: bool) -> None:
    d = _columns(1, 300)
    cols = [d[:, k] for k in range(5)]
    if same_tau:
        cols[4] = cols[2]  # τ from κ_s's r‴: one object, projected once
    rng = np.random.default_rng(2)
    g = rng.normal(size=(5, 5))
    g = g @ g.T
    gram = np.einsum("ab,n->abn", g, rng.uniform(0.5, 2.0, d.shape[0])).copy() if per_sample else g
    monkeypatch.setattr(delta_method, "ENABLED", False)
    want = delta_method.delta_var(cols, gram, 0.3)
    monkeypatch.setattr(delta_method, "ENABLED", True)
    monkeypatch.setattr(delta_method, "COMPILED_MIN", 0)
    monkeypatch.setattr(delta_method, "UNLOADED_MIN", 0)  # also while numba is not imported
    got = delta_method.delta_var(cols, gram, 0.3)
    assert delta_method._var_loop.is_compiled
    assert np.isnan(want).any() and np.isfinite(want).sum() > 0.9 * want.size
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(("n", "big", "step", "close"),
                         [(400, 20, 7, True), (1003, 10, 4, False), (50, 5, 2, True)])
def test_compiled_interpolation_is_np_interp(monkeypatch: pytest.MonkeyPatch, n: int, big: int, step: int,
                                             close: bool) -> None:
    """np.interp's bits (and their square roots) from the compiled loop and from the numpy chunks,
    with a negative value and a constant row among the grid values, and with a NaN and infs
    among them (np.interp's rule next to them: the finite neighbour of an inf keeps its value,
    the samples in between are inf; ramp·slope + left value gave NaN there, 0·inf)."""
    at = se_grid.grid_samples(n, big, step, close)
    vals = np.random.default_rng(n).uniform(0.0, 1e-3, (5, at.size))
    vals[4, 9] = -1e-4
    vals[3] = 0.5  # constant: the filled path
    want = np.stack([np.interp(np.arange(n), at, v) for v in vals])
    bad = vals.copy()
    bad[1, 3], bad[2, 7], bad[0, -1] = np.nan, np.inf, np.inf
    bad[4, big + 2:big + 4] = np.inf
    want_bad = np.stack([np.interp(np.arange(n), at, v) for v in bad])
    monkeypatch.setattr(se_grid, "COMPILED_MIN", 0)
    monkeypatch.setattr(se_grid, "UNLOADED_MIN", 0)  # also while numba is not imported
    got = {}
    with np.errstate(invalid="ignore"):
        root = np.sqrt(want)
        for enabled in (False, True):  # the numpy chunks, then the compiled loop
            monkeypatch.setattr(se_grid, "ENABLED", enabled)
            np.testing.assert_array_equal(se_grid.interpolate_grid(vals, n, big, step, close), want)
            np.testing.assert_array_equal(se_grid.interpolate_grid(vals[1], n, big, step, close), want[1])
            rooted = se_grid.interpolate_grid(vals, n, big, step, close, root=True)
            np.testing.assert_array_equal(rooted, root)
            got[enabled] = [se_grid.interpolate_grid(bad, n, big, step, close, root=r) for r in (False, True)]
    assert np.isnan(want_bad).any() and np.isinf(want_bad).any() and se_grid._interpolate_rows.is_compiled
    with np.errstate(invalid="ignore"):
        root_bad = np.sqrt(want_bad)
    for side in (False, True):
        np.testing.assert_array_equal(got[side][0], want_bad)
        np.testing.assert_array_equal(got[side][1], root_bad)
    # the finite grid samples next to an inf keep their values (not NaN)
    k = int(np.flatnonzero(np.isinf(bad[2]))[0])
    assert np.isfinite(got[False][0][2, at[k - 1]]) and np.isfinite(got[True][0][2, at[k + 1]])


@pytest.mark.parametrize(("n", "big", "step"), [(400, 20, 7), (3000, 30, 5)])
def test_short_interpolation_is_the_chunk_loop(monkeypatch: pytest.MonkeyPatch, n: int, big: int,
                                               step: int) -> None:
    """The numpy interpolation up to NP_INTERP_MAX samples (np.interp row by row) gives the bits
    of the chunk loop above it, and both np.interp's, with and without the square roots: rows
    with a NaN, infs (also at the tail's end), a constant row, a negative value."""
    at = se_grid.grid_samples(n, big, step, True)
    vals = np.random.default_rng(n + 1).uniform(0.0, 1e-3, (6, at.size))
    vals[0, 5], vals[1, 11], vals[1, -big - 1] = np.nan, np.inf, np.inf
    vals[2] = 0.25  # constant
    vals[5, 30] = -1e-4
    want = np.stack([np.interp(np.arange(n), at, v) for v in vals])
    monkeypatch.setattr(se_grid, "ENABLED", False)
    got = {}
    with np.errstate(invalid="ignore"):
        for batch in (0, se_grid.NP_INTERP_MAX):  # the chunk loop, then np.interp's rows
            monkeypatch.setattr(se_grid, "NP_INTERP_MAX", batch)
            got[batch] = [se_grid.interpolate_grid(vals, n, big, step, True, root=r) for r in (False, True)]
            got[batch].append(se_grid.interpolate_grid(vals[3], n, big, step, True))
            got[batch].append(se_grid.interpolate_grid(vals[[2, 4]], n, big, step, True, root=True))
        root = np.sqrt(want)
    for res in got.values():
        np.testing.assert_array_equal(res[0], want)
        np.testing.assert_array_equal(res[1], root)
        np.testing.assert_array_equal(res[2], want[3])
        np.testing.assert_array_equal(res[3], root[[2, 4]])
    assert np.isnan(want).any() and np.isinf(want).any()


class _Kernel:
    """A stand-in compiled loop: whether numba's cache holds it, whether it is compiled; its
    compiled dispatcher must not be asked for (the numpy path must run)."""

    def __init__(self, cached: bool, compiled: bool = False) -> None:
        self.cached, self.is_compiled = cached, compiled

    def cache_index_exists(self) -> bool:
        return self.cached

    def compiled(self):
        raise AssertionError("the compiled loop was chosen")


@pytest.mark.parametrize("cached", [True, False])
def test_rule_follows_the_cache_and_the_kernel_mode(cached: bool) -> None:
    """auto: below the size threshold numpy; from it compiled with a cached kernel, without one
    only from COLD_FACTOR × it; always once compiled; TRAJSIG_SHORT_KERNEL's fixed modes win."""
    from trajsig.signature.estimation import se_kernel_rule, short_path

    k = _Kernel(cached)
    rule = se_kernel_rule.use_compiled
    with short_path.using("auto"):
        assert not rule(k, 999, 1000)
        assert rule(k, 1000, 1000) == cached
        assert rule(k, 4999, 1000) == cached
        assert rule(k, 5000, 1000)
        assert rule(_Kernel(cached, compiled=True), 10, 1000)
    with short_path.using("numpy"):
        assert not rule(_Kernel(cached, compiled=True), 10**7, 1000)
    with short_path.using("compiled"):
        assert rule(k, 10, 1000)
    big = tau_smoothing_kernel.MIN_WORK  # the τ smoothing by size only, in every mode (its bits)
    for mode in ("numpy", "compiled", "auto"):
        with short_path.using(mode):
            assert tau_smoothing_kernel.use_kernel(big, 1) and not tau_smoothing_kernel.use_kernel(big - 1, 1)


def test_numpy_mode_keeps_the_loops_off(monkeypatch: pytest.MonkeyPatch) -> None:
    """With TRAJSIG_SHORT_KERNEL=numpy (short_path.using) a call above the size thresholds runs
    the numpy blocks and chunks (np.interp's bits); in auto the same call asks for the compiled
    loop (the stand-in raises)."""
    from trajsig.signature.estimation import short_path

    d = _columns(3, 120)
    cols = [d[:, k] for k in range(5)]
    g = np.eye(5)
    monkeypatch.setattr(delta_method, "_var_loop", _Kernel(True))
    monkeypatch.setattr(se_grid, "_interpolate_rows", _Kernel(True))
    monkeypatch.setattr(delta_method, "COMPILED_MIN", 10)
    monkeypatch.setattr(se_grid, "COMPILED_MIN", 10)
    monkeypatch.setattr(delta_method, "UNLOADED_MIN", 10)  # whether or not numba is imported
    monkeypatch.setattr(se_grid, "UNLOADED_MIN", 10)
    n, big, step = 400, 20, 7
    at = se_grid.grid_samples(n, big, step, True)
    vals = np.random.default_rng(0).uniform(0.0, 1.0, (2, at.size))
    with short_path.using("numpy"):
        out = delta_method.delta_var(cols, g, 0.1)
        assert np.isfinite(out[:, 10:]).mean() > 0.9
        got = se_grid.interpolate_grid(vals, n, big, step, True)
        np.testing.assert_array_equal(got, np.stack([np.interp(np.arange(n), at, v) for v in vals]))
    with short_path.using("auto"), pytest.raises(AssertionError, match="compiled loop was chosen"):
        delta_method.delta_var(cols, g, 0.1)
    with short_path.using("auto"), pytest.raises(AssertionError, match="compiled loop was chosen"):
        se_grid.interpolate_grid(vals, n, big, step, True)


@pytest.mark.parametrize("cached", [True, False])
def test_rule_waits_for_numba_to_be_imported(monkeypatch: pytest.MonkeyPatch, cached: bool) -> None:
    """auto, numba not imported yet: compiled only from the loop's ``unloaded_min`` (cold cache:
    COLD_FACTOR × it), or once the kernel is compiled; once something imported numba, from the
    size threshold as before. A 60 000-sample delta method (above COMPILED_MIN) then stays on the
    numpy blocks (the stand-in raises if asked)."""
    from trajsig.signature.estimation import se_kernel_rule, short_path

    rule = se_kernel_rule.use_compiled
    k = _Kernel(cached)
    monkeypatch.setattr(short_path, "import_seconds", lambda: short_path.NUMBA_IMPORT_S)  # not imported
    with short_path.using("auto"):
        assert not rule(k, 10**6, 1000, 10**7)
        assert rule(k, 10**7, 1000, 10**7) == cached
        assert rule(k, 5 * 10**7, 1000, 10**7)
        assert rule(_Kernel(cached, compiled=True), 10, 1000, 10**7)
        assert rule(k, 1000, 1000) == cached  # no unloaded_min: the size threshold alone
        monkeypatch.setattr(delta_method, "_var_loop", _Kernel(True))
        d = _columns(3, 60_000)
        out = delta_method.delta_var([d[:, j] for j in range(5)], np.eye(5), 0.1)
        assert out.shape == (5, 60_000) and np.isfinite(out[:, 10:]).mean() > 0.9
    monkeypatch.setattr(short_path, "import_seconds", lambda: 0.0)  # imported by something else
    with short_path.using("auto"):
        assert not rule(k, 999, 1000, 10**7)
        assert rule(k, 1000, 1000, 10**7) == cached
        assert rule(k, 5000, 1000, 10**7)


@pytest.mark.parametrize("cached", [True, False])
def test_rule_rents_below_the_threshold(monkeypatch: pytest.MonkeyPatch, cached: bool) -> None:
    """auto, numba imported and some kernel compiled: below the size threshold each call books
    samples × saved_per_sample, and the loop runs once the account of both loops reaches
    LOADED_PRICE_S (cold cache: never below the threshold); without a compiled kernel, without
    numba or without a saving per sample, no rental; the fixed modes win."""
    from trajsig.signature import lazy_jit
    from trajsig.signature.estimation import se_kernel_rule, short_path

    rule = se_kernel_rule.use_compiled
    price = se_kernel_rule.LOADED_PRICE_S
    monkeypatch.setattr(se_kernel_rule, "_account", [0.0])
    monkeypatch.setattr(short_path, "import_seconds", lambda: 0.0)
    monkeypatch.setattr(lazy_jit, "any_compiled", lambda: False)
    k, other = _Kernel(cached), _Kernel(cached)
    per = price / 3500.0  # 1000 samples book 2/7 of the price: the 4th call reaches it
    with short_path.using("auto"):
        for _ in range(6):  # numba's code generator not set up: nothing booked
            assert not rule(k, 1000, 10**6, 10**7, per)
        assert se_kernel_rule._account[0] == 0.0
        monkeypatch.setattr(lazy_jit, "any_compiled", lambda: True)
        assert not rule(k, 1000, 10**6, 10**7, 0.0)  # no saving given: no rental
        got = [rule(k, 1000, 10**6, 10**7, per) for _ in range(3)] + [rule(other, 1000, 10**6, 10**7, per)]
        assert got == ([False, False, False, True] if cached else [False] * 4)  # one account for both
        assert rule(k, 10, 10**6, 10**7, per) == cached
        se_kernel_rule.reset()
        assert se_kernel_rule._account[0] == 0.0
        assert not rule(k, 1000, 10**6, 10**7, per)
        monkeypatch.setattr(short_path, "import_seconds", lambda: short_path.NUMBA_IMPORT_S)  # not imported
        se_kernel_rule.reset()
        for _ in range(8):
            assert not rule(k, 1000, 10**6, 10**7, per)
    with short_path.using("numpy"):
        assert not rule(_Kernel(True, compiled=True), 10**8, 1000, 10**7, per)


def test_any_compiled_follows_the_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    """lazy_jit.any_compiled() is False until some LazyKernel gets its dispatcher, True after."""
    from trajsig.signature import lazy_jit

    monkeypatch.setattr(lazy_jit, "_any_compiled", [False])
    kernel = lazy_jit.lazy_jit()(lambda x: x + 1.0)
    assert not lazy_jit.any_compiled()
    assert kernel(2.0) == 3.0  # below min_size (a helper): plain Python, nothing compiled
    assert not lazy_jit.any_compiled() and not kernel.is_compiled
    assert kernel.compiled()(2.0) == 3.0
    assert lazy_jit.any_compiled() and kernel.is_compiled
