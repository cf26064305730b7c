"""The NumPy wavefront DTW against the compiled kernel (the same bits), the band in both forms,
the engine's choice between them, and a first call that compiles nothing."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.errors import InputError
from trajsig.signature.lazy_jit import lazy_jit
from trajsig.signature.matching import dtw_engine
from trajsig.signature.matching.dtw import dtw, dtw_distance
from trajsig.signature.matching.dtw_kernels import band_nb
from trajsig.signature.matching.dtw_wavefront import band_limits


@st.composite
def case(draw):
    p_n, q_n, c_n = draw(st.integers(1, 30)), draw(st.integers(1, 30)), draw(st.integers(1, 4))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    a = rng.normal(size=(p_n, c_n)).cumsum(0)
    b = rng.normal(size=(q_n, c_n)).cumsum(0)
    if draw(st.booleans()):  # integer values: many exactly tied candidates (tie-breaking)
        a, b = np.round(a), np.round(b)
    if c_n > 1 and draw(st.booleans()):  # NaN channels; one channel finite per sample
        for x in (a, b):
            m = rng.random(x.shape) < 0.3
            m[:, 0] = False
            x[m] = np.nan
    mode = draw(st.sampled_from(["plain", "window", "begin", "end", "both"]))
    weights = draw(st.sampled_from([None, "random", "zero"]))
    w = None if weights is None else rng.uniform(0.2, 2.0, size=c_n)
    if weights == "zero" and c_n > 1:
        w[-1] = 0.0
    return a, b, dict(step=draw(st.sampled_from(["symmetric1", "symmetric2"])),
                      metric=draw(st.sampled_from(["l2", "l1", "sqeuclidean"])),
                      window=draw(st.integers(0, 5)) if mode == "window" else None,
                      open_begin=mode in ("begin", "both"), open_end=mode in ("end", "both"),
                      weights=w)


def _all_results(a, b, kw):
    """Everything the two engines must agree on: results with and without the path, the
    distance, and the distance abandoned at (and just above) its own value."""
    out = []
    for path in (True, False):
        try:
            out.append(dtw(a, b, return_path=path, **kw).to_dict(include_path=True))
        except InputError as e:  # no finite-cost alignment (a zero weight and NaN channels)
            out.append(str(e))
    u = dtw_distance(a, b, **kw)
    return out, u, dtw_distance(a, b, cutoff=u, **kw), dtw_distance(a, b, cutoff=u * 1.0001, **kw)


@settings(max_examples=100, deadline=None)
@given(case())
def test_wavefront_gives_the_compiled_kernels_bits(c):
    a, b, kw = c
    with dtw_engine.using("numpy"):
        ours = _all_results(a, b, kw)
    with dtw_engine.using("compiled"):
        assert ours == _all_results(a, b, kw)  # floats compared with ==: the same bits


def test_wavefront_bits_at_bench_sizes():
    """300 × 300 and 400 × 1000 × 4 (long rows, the path across many anti-diagonals)."""
    rng = np.random.default_rng(5)
    for p_n, q_n in ((300, 300), (400, 1000)):
        a, b = rng.normal(size=(p_n, 4)).cumsum(0), rng.normal(size=(q_n, 4)).cumsum(0)
        got = {}
        for mode in ("numpy", "compiled"):
            with dtw_engine.using(mode):
                r = dtw(a, b)
                got[mode] = (r.u, r.path.tolist(), dtw_distance(a, b, window=20))
        assert got["numpy"] == got["compiled"]


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60), st.integers(1, 60), st.integers(-1, 15))
def test_band_limits_equal_the_compiled_band(p_n, q_n, r):
    lo, hi = band_limits(p_n, q_n, float(r))
    lo2, hi2 = np.empty(p_n, np.int64), np.empty(p_n, np.int64)
    band_nb(p_n, q_n, float(r), lo2, hi2)
    assert lo.tolist() == lo2.tolist() and hi.tolist() == hi2.tolist()


class _Kernel:
    def __init__(self, compiled, cached):
        self.is_compiled, self._cached = compiled, cached

    def cache_index_exists(self):
        return self._cached


@pytest.mark.parametrize("cached, price", [(True, dtw_engine.LOAD_S), (False, dtw_engine.COMPILE_S)])
def test_engine_switches_when_the_wavefront_time_reaches_the_price(monkeypatch, cached, price):
    monkeypatch.setitem(dtw_engine._state, "mode", "auto")
    monkeypatch.setitem(dtw_engine._state, "spent", 0.0)
    monkeypatch.setitem(dtw_engine._state, "price", None)
    k = (_Kernel(False, cached),)
    assert not dtw_engine.use_compiled(k, 0.01)
    assert dtw_engine.use_compiled(k, price)  # one call predicted to cost the price
    dtw_engine.charge(price - 0.02)
    assert not dtw_engine.use_compiled(k, 0.01)
    assert dtw_engine.use_compiled(k, 0.03)
    assert dtw_engine.use_compiled((_Kernel(True, False),), 0.0)  # already loaded: always
    dtw_engine.set_mode("numpy")
    assert dtw_engine.use_compiled(k, 0.0, dtw_engine.WAVEFRONT_MAX_CELLS + 1)  # memory bound
    assert not dtw_engine.use_compiled(k, 0.0, dtw_engine.WAVEFRONT_MAX_CELLS)


def test_bad_engine_mode():
    with pytest.raises(ValueError, match="mode must be one of"):
        dtw_engine.set_mode("fast")


def test_cache_index_found_and_stale(tmp_path, monkeypatch):
    """``cache_index_exists`` finds numba's index file beside the source and not after the
    source changes."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    src = tmp_path / "kern_mod.py"
    src.write_text("def twice(x):\n    return 2.0 * x\n")
    ns: dict = {}
    exec(compile(src.read_text(), str(src), "exec"), ns)
    k = lazy_jit(min_size=0, cache=True)(ns["twice"])
    assert not k.cache_index_exists()
    index = tmp_path / "__pycache__" / f"kern_mod.twice-1.py{sys.version_info[0]}{sys.version_info[1]}.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    os.utime(index, (src.stat().st_mtime + 1,) * 2)
    assert k.cache_index_exists()
    os.utime(src, (index.stat().st_mtime + 1,) * 2)
    assert not k.cache_index_exists()


def test_first_dtw_with_an_empty_cache_compiles_nothing(tmp_path):
    """A fresh interpreter with an empty numba cache: the first dtw() of 200 × 4 samples answers
    without importing numba (and with the compiled kernel's value)."""
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from trajsig.signature.matching.dtw import dtw
        rng = np.random.default_rng(0)
        r = dtw(rng.normal(size=(200, 4)), rng.normal(size=(190, 4)))
        print(repr(r.u), 'numba' in sys.modules)
    """)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "TRAJSIG_DTW_KERNEL": "auto"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)
    u, numba_loaded = out.stdout.split()
    assert numba_loaded == "False"
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(200, 4)), rng.normal(size=(190, 4))
    with dtw_engine.using("compiled"):
        assert float(u) == dtw(a, b).u
