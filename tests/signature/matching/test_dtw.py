"""DTW kernels against a plain-Python reference, closed-form cases, dtaidistance and curves."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.matching import dtw_engine
from trajsig.signature.matching.compare import compare_signatures
from trajsig.signature.matching.dtw import band, dtw, dtw_distance


def _ref_cost(x: np.ndarray, y: np.ndarray, w: np.ndarray, metric: str) -> float:
    ok = ~(np.isnan(x) | np.isnan(y))
    if not ok.any():
        return math.inf
    diff = np.abs(x[ok] - y[ok])
    acc = float(np.sum(w[ok] * (diff if metric == "l1" else diff * diff))) * w.sum() / w[ok].sum()
    return math.sqrt(acc) if metric == "l2" else acc


def ref_dtw(a, b, step="symmetric2", window=None, open_begin=False, open_end=False, metric="l2", w=None):
    """Full-matrix textbook DTW with the module's conventions: (u, ubar, normalized, length, start, end)."""
    p_n, q_n = len(a), len(b)
    w = np.ones(a.shape[1]) if w is None else np.asarray(w, float)
    lo, hi = band(p_n, q_n, window)
    wd = 2.0 if step == "symmetric2" else 1.0
    big = math.inf
    acc = np.full((p_n, q_n), big)
    start = np.zeros((p_n, q_n), int)
    length = np.zeros((p_n, q_n), int)
    for i in range(p_n):
        for j in range(lo[i], hi[i] + 1):
            d = _ref_cost(a[i], b[j], w, metric)
            if i == 0:
                if open_begin or j == 0:
                    acc[i, j], start[i, j], length[i, j] = wd * d, j, 1
                else:
                    acc[i, j] = acc[i, j - 1] + d
                    start[i, j], length[i, j] = start[i, j - 1], length[i, j - 1] + 1
                continue
            cands = []
            if j > 0:
                cands.append((acc[i - 1, j - 1] + wd * d, i - 1, j - 1))
            cands.append((acc[i - 1, j] + d, i - 1, j))
            if j > lo[i]:
                cands.append((acc[i, j - 1] + d, i, j - 1))
            v, pi, pj = min(cands, key=lambda c: c[0])
            acc[i, j] = v
            start[i, j], length[i, j] = start[pi, pj], length[pi, pj] + 1
    if open_end:
        js = range(lo[-1], hi[-1] + 1)
        j_end = min(js, key=lambda j: acc[-1, j] / (p_n + j - start[-1, j] + 1))
    else:
        j_end = q_n - 1
    u = acc[-1, j_end]
    span = j_end - start[-1, j_end] + 1 if (open_begin or open_end) else q_n
    norm = u / (p_n + span) if step == "symmetric2" else u / length[-1, j_end]
    return u, 2 * u / (p_n + span), norm, length[-1, j_end], start[-1, j_end], j_end


def path_cost(a, b, path, step, metric="l2", w=None):
    w = np.ones(a.shape[1]) if w is None else w
    wd = 2.0 if step == "symmetric2" else 1.0
    total = wd * _ref_cost(a[path[0, 0]], b[path[0, 1]], w, metric)
    for (i0, j0), (i1, j1) in itertools.pairwise(path):
        d = _ref_cost(a[i1], b[j1], w, metric)
        total += wd * d if (i1 - i0 == 1 and j1 - j0 == 1) else d
    return total


def check_path(res, p_n, q_n, lo, hi):
    path = res.path
    assert path.shape == (res.path_length, 2)
    steps = np.diff(path, axis=0)
    assert np.all((steps == [1, 0]).all(1) | (steps == [0, 1]).all(1) | (steps == [1, 1]).all(1))
    assert path[0, 0] == 0 and path[-1, 0] == p_n - 1
    assert path[0, 1] == res.b_start and path[-1, 1] == res.b_end
    assert np.all(path[:, 1] >= lo[path[:, 0]]) and np.all(path[:, 1] <= hi[path[:, 0]])


@st.composite
def dtw_case(draw):
    p_n = draw(st.integers(1, 11))
    q_n = draw(st.integers(1, 11))
    c_n = draw(st.integers(1, 5))  # 4 = the unrolled signature path
    seed = draw(st.integers(0, 2**31 - 1))
    nan_p = draw(st.sampled_from([0.0, 0.0, 0.3]))
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(p_n, c_n))
    b = rng.normal(size=(q_n, c_n))
    if nan_p and c_n > 1:
        for x in (a, b):
            m = rng.random(x.shape) < nan_p
            m[:, 0] = False  # keep one finite channel per sample
            x[m] = np.nan
    step = draw(st.sampled_from(["symmetric1", "symmetric2"]))
    metric = draw(st.sampled_from(["l2", "l1", "sqeuclidean"]))
    mode = draw(st.sampled_from(["plain", "window", "begin", "end", "both"]))
    window = draw(st.integers(0, 4)) if mode == "window" else None
    ob = mode in ("begin", "both")
    oe = mode in ("end", "both")
    w = rng.uniform(0.2, 2.0, size=c_n) if draw(st.booleans()) else None
    return a, b, step, metric, window, ob, oe, w


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
@settings(max_examples=120, deadline=None)
@given(case=dtw_case())
def test_kernel_matches_reference(engine, case):
    """Both implementations (:mod:`~trajsig.signature.matching.dtw_engine`) against the reference."""
    with dtw_engine.using(engine):
        _check_against_reference(case)


def _check_against_reference(case):
    a, b, step, metric, window, ob, oe, w = case
    u, ubar, norm, length, j0, j1 = ref_dtw(a, b, step, window, ob, oe, metric, w)
    res = dtw(a, b, step=step, window=window, open_begin=ob, open_end=oe, metric=metric, weights=w)
    assert res.u == pytest.approx(u, rel=1e-12, abs=1e-12)
    if (res.path_length, res.b_start, res.b_end) != (length, j0, j1):
        # Several optimal paths: with one channel, |a0-b0| + |a1-b0| = |a0-b1| + |a1-b1| = a1 - a0
        # whenever b0, b1 lie between a0 and a1, so open-begin starts tie and rounding picks one.
        # The kernel's own (optimal: same u, and its path costs u below) path then fixes the
        # normalisations, which must be consistent with it.
        length, j0, j1 = res.path_length, res.b_start, res.b_end
        span = j1 - j0 + 1 if (ob or oe) else len(b)
        ubar = 2 * u / (len(a) + span)
        norm = u / (len(a) + span) if step == "symmetric2" else u / length
    assert res.ubar == pytest.approx(ubar, rel=1e-12, abs=1e-12)
    assert res.normalized == pytest.approx(norm, rel=1e-12, abs=1e-12)
    assert (res.path_length, res.b_start, res.b_end) == (length, j0, j1)
    lo, hi = band(len(a), len(b), window)
    check_path(res, len(a), len(b), lo, hi)
    # the path really has cost u
    assert path_cost(a, b, res.path, step, metric, w) == pytest.approx(u, rel=1e-12, abs=1e-12)
    # the path-free kernels agree
    nop = dtw(a, b, step=step, window=window, open_begin=ob, open_end=oe, metric=metric, weights=w,
              return_path=False)
    assert (nop.u, nop.path_length, nop.b_start, nop.b_end) == (res.u, length, j0, j1)
    assert nop.path is None
    assert dtw_distance(a, b, step=step, window=window, open_begin=ob, open_end=oe, metric=metric,
                        weights=w) == pytest.approx(u, rel=1e-12, abs=1e-12)


def test_tied_open_begin_starts_give_a_consistent_optimal_path():
    """Two optimal open-begin paths of cost 3 (exact in floats): (0,0),(1,0),(2,1) from b[0]
    and (0,1),(1,1),(2,1) from b[1]; either may be returned, with ubar = 2u / (p + span) of the
    one returned."""
    a, b = np.array([[0.0], [3.0], [1.0]]), np.array([[2.0], [1.0]])
    res = dtw(a, b, step="symmetric1", open_begin=True)
    assert res.u == 3.0
    paths = {0: [[0, 0], [1, 0], [2, 1]], 1: [[0, 1], [1, 1], [2, 1]]}
    assert res.path.tolist() == paths[res.b_start]
    assert res.ubar == pytest.approx(2 * 3.0 / (3 + (res.b_end - res.b_start + 1)), rel=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 12))
def test_band_is_connected_and_contains_ends(p_n, q_n, r):
    lo, hi = band(p_n, q_n, r)
    assert lo[0] == 0 and hi[-1] == q_n - 1
    assert np.all(lo <= hi) and np.all(np.diff(lo) >= 0) and np.all(np.diff(hi) >= 0)
    assert np.all(lo[1:] <= hi[:-1] + 1)
    if p_n > 1:
        c = np.arange(p_n) * (q_n - 1) / (p_n - 1)
        # every cell within r of the rescaled diagonal is inside the band
        assert np.all(lo <= np.maximum(np.ceil(c - r - 1e-9), 0))
        assert np.all(hi >= np.minimum(np.floor(c + r + 1e-9), q_n - 1))


def test_diagonal_window_is_euclidean():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(25, 4)), rng.normal(size=(25, 4))
    res = dtw(a, b, step="symmetric1", window=0)
    assert res.u == pytest.approx(np.linalg.norm(a - b, axis=1).sum(), rel=1e-13)
    assert res.path_length == 25
    np.testing.assert_array_equal(res.path, np.column_stack([np.arange(25)] * 2))


@pytest.mark.parametrize("p_n,q_n", [(7, 7), (5, 13), (20, 3), (1, 9)])
def test_constant_cost_closed_forms(p_n, q_n):
    a, b = np.zeros((p_n, 2)), np.full((q_n, 2), [3.0, 4.0])  # d = 5 everywhere
    s2 = dtw(a, b, step="symmetric2")
    assert s2.u == pytest.approx(5.0 * (p_n + q_n))  # weights sum to P+Q on every path
    assert s2.normalized == pytest.approx(5.0)
    assert s2.ubar == pytest.approx(10.0)
    s1 = dtw(a, b, step="symmetric1")
    assert s1.path_length == max(p_n, q_n)  # the cheapest path is the shortest
    assert s1.u == pytest.approx(5.0 * max(p_n, q_n))
    assert s1.normalized == pytest.approx(5.0)


def test_identical_is_zero_and_symmetric():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(30, 4)), rng.normal(size=(45, 4))
    assert dtw(a, a).u == 0.0
    for step in ("symmetric1", "symmetric2"):
        assert dtw(a, b, step=step).u == pytest.approx(dtw(b, a, step=step).u, rel=1e-13)


def test_nan_channels_are_dropped_and_renormalised():
    a = np.array([[1.0, np.nan], [2.0, 5.0]])
    b = np.array([[4.0, 7.0]])
    # pair (0,0): only channel 0, renormalised by W/W_used = 2 → sqrt(2*9); pair (1,0): sqrt(4+4)
    res = dtw(a, b, step="symmetric1")
    assert res.u == pytest.approx(math.sqrt(18.0) + math.sqrt(8.0), rel=1e-14)
    l1 = dtw(a, b, step="symmetric1", metric="l1", weights=[1.0, 3.0])
    assert l1.u == pytest.approx(3.0 * 4.0 / 1.0 + (2.0 + 3.0 * 2.0), rel=1e-14)


def test_matches_dtaidistance_c_implementation():
    dtai = pytest.importorskip("dtaidistance.dtw_ndim")
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(120, 4)), rng.normal(size=(90, 4))
    ref = dtai.distance_fast(a, b)
    ours = math.sqrt(dtw_distance(a, b, step="symmetric1", metric="sqeuclidean"))
    assert ours == pytest.approx(ref, rel=1e-12)


def test_subsequence_finds_the_embedded_part():
    rng = np.random.default_rng(11)
    ref = np.cumsum(rng.normal(size=(200, 3)), axis=0)
    part = ref[70:130] + rng.normal(scale=0.01, size=(60, 3))
    res = dtw(part, ref, open_begin=True, open_end=True)
    assert abs(res.b_start - 70) <= 1 and abs(res.b_end - 129) <= 1
    assert res.normalized < 0.05
    full = dtw(part, ref)
    assert full.normalized > 10 * res.normalized
    oe = dtw(ref[:80], ref, open_end=True)  # a prefix
    assert oe.u == 0.0 and oe.b_end == 79


def test_early_abandon_cutoff():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(50, 4)), rng.normal(size=(60, 4))
    u = dtw_distance(a, b)
    assert dtw_distance(a, b, cutoff=u * 1.0001) == pytest.approx(u)
    assert dtw_distance(a, b, cutoff=u * 0.5) == math.inf


@pytest.mark.parametrize("kwargs,msg", [
    ({"a": np.zeros((0, 4))}, "empty"),
    ({"a": np.full((3, 4), np.inf)}, "infinite"),
    ({"a": np.full((3, 4), np.nan)}, "no finite channel"),
    ({"b": np.zeros((5, 3))}, "channels"),
    ({"step": "asymmetric"}, "step"),
    ({"metric": "cosine"}, "metric"),
    ({"window": -1}, "window"),
    ({"window": 3, "open_end": True}, "window"),
    ({"weights": [1, 1, 1]}, "weights"),
])
def test_bad_input(kwargs, msg):
    args = {"a": np.zeros((5, 4)), "b": np.ones((6, 4))}
    args.update(kwargs)
    a, b = args.pop("a"), args.pop("b")
    with pytest.raises(InputError, match=msg):
        dtw(a, b, **args)


def test_time_warped_copy_small_different_shape_large():
    """docs/matching.md §1–2 check: same shape with other timing and sampling ≪ a different shape."""
    ref = curves.conical_helix(n=150, beta=0.0).signature()
    warped = curves.conical_helix(n=110, beta=0.9).signature()
    other = curves.viviani(n=150, beta=0.0).signature()
    other2 = curves.trefoil(n=130, beta=0.3).signature()
    assert compare_signatures(ref, ref).ubar == 0.0
    for step in ("symmetric1", "symmetric2"):
        same = compare_signatures(ref, warped, step=step)
        diff = min(compare_signatures(ref, other, step=step).ubar,
                   compare_signatures(ref, other2, step=step).ubar)
        assert same.ubar < 0.3
        assert diff > 5.0
        assert diff > 30 * same.ubar


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 40), st.integers(2, 40))
def test_symmetries(seed, p_n, q_n):
    """Swapping the inputs never changes u; reversing both keeps u for symmetric1 (unit cell
    weights) — for symmetric2 the diagonal weight sits on the step's end cell, so it may not."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(p_n, 3)), rng.normal(size=(q_n, 3))
    for step in ("symmetric1", "symmetric2"):
        assert dtw_distance(a, b, step=step) == pytest.approx(dtw_distance(b, a, step=step), rel=1e-12)
    assert dtw_distance(a[::-1], b[::-1], step="symmetric1") == pytest.approx(
        dtw_distance(a, b, step="symmetric1"), rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.6, 1.7))
def test_warped_resampling_is_cheap(seed, power):
    """A smooth sequence against a monotonically re-timed copy of itself costs far less than
    against an unrelated smooth sequence (ū of the copy → 0 as the sampling gets denser)."""
    rng = np.random.default_rng(seed)
    freq = rng.uniform(0.5, 2.0, size=3)
    phase = rng.uniform(0, 2 * np.pi, size=3)
    def curve(s):
        return np.sin(2 * np.pi * freq * s[:, None] + phase)
    s = np.linspace(0, 1, 120)
    warped = curve(np.linspace(0, 1, 90) ** power)
    other = np.sin(2 * np.pi * rng.uniform(0.5, 2.0, size=3) * s[:, None] + rng.uniform(0, 6, 3))
    same = dtw(curve(s), warped)
    diff = dtw(curve(s), other)
    assert same.ubar < 0.12  # measured ≤ 0.094 over 600 cases
    assert diff.ubar > 8 * same.ubar  # measured ratio ≥ 15.7
