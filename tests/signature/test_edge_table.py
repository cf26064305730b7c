"""The measured edge rule's tables (window_edge.edge_sq_table: orthonormal projections of all
windows in one product; window_edge._edge_tables: the filters' norms from the orthonormal
bases) against brute-force filters (the pseudo-inverse weights of polyfit.uniform_weights,
window by window), and the window choice they feed."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation import window_edge as WE
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import uniform_weights


def _setup(n: int, seed: int):
    c = curves.helix(n=n)
    x = c.xyz + np.random.default_rng(seed).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    x = x - x[0]
    cands = W._candidates(n, (4, 5, 6, 7, 8), None)
    kmax = min(40, max(3, (n - 1) // 4))
    use = tuple(cc for cc in cands
                if max(2 * max(cc[0] + 2, cc[1] + 2) + 1, kmax + max(cc[0] + 2, cc[1] + 2)) <= n)
    return np.concatenate([x, x[::-1]], axis=1), WE._edge_tables(use, kmax), kmax


def _edge_weights(me: int, pe: int, k: int) -> np.ndarray:
    """(5, k, L) weights (per unit half-width) of derivatives 0..4 at the first k samples with edge
    fit (me, pe): rows of the shifted first window for i < me, the centred me-window beyond."""
    w = uniform_weights(me, pe).transpose(1, 0, 2)  # (J+1, offsets, taps)
    out = np.zeros((5, k, max(2 * me + 1, k + me)))
    r = min(k, me)
    out[:, :r, :2 * me + 1] = w[:, :r]
    for i in range(r, k):
        out[:, i, i - me:i + me + 1] = w[:, me]
    return out


def _filters(me: int, pe: int, mr: int, kmax: int) -> tuple[np.ndarray, np.ndarray]:
    """The edge fit's and its reference's filters (5, kmax, L) on a common length, ÷ m^j."""
    scale = np.arange(5)[:, None, None]
    we, wr = _edge_weights(me, pe, kmax), _edge_weights(mr, pe + 2, kmax)
    length = max(we.shape[2], wr.shape[2])
    a, b = np.zeros((5, kmax, length)), np.zeros((5, kmax, length))
    a[:, :, :we.shape[2]] = we / float(me) ** scale
    b[:, :, :wr.shape[2]] = wr / float(mr) ** scale
    return a, b


def _brute_force(ends: np.ndarray, tab: dict, kmax: int) -> np.ndarray:
    """Each candidate's edge fit and reference as explicit filters over the first samples."""
    out = np.empty((tab["m"].size, 5, kmax))
    for c, (me, pe, mr) in enumerate(zip(tab["m"], tab["p"], tab["mr"], strict=True)):
        a, b = _filters(int(me), int(pe), int(mr), kmax)
        out[c] = np.sum(((a - b) @ ends[:a.shape[2]]) ** 2, axis=2)
    return out


@pytest.mark.parametrize("n", [30, 150])
def test_edge_norms_match_brute_force_filters(n: int) -> None:
    """The cumulative ‖w_e‖², ‖w_e − w_ref‖² of _edge_tables (orthonormal bases) against the
    explicit filters: to rounding (measured ≤ 1.4e-12 relative per entry at n = 150)."""
    _, tab, kmax = _setup(n, 0)
    for c, (me, pe, mr) in enumerate(zip(tab["m"], tab["p"], tab["mr"], strict=True)):
        a, b = _filters(int(me), int(pe), int(mr), kmax)
        nw = np.cumsum(np.sum(a**2, axis=2), axis=1)
        nd = np.cumsum(np.sum((a - b) ** 2, axis=2), axis=1)
        np.testing.assert_allclose(tab["nw"][c], nw, rtol=1e-10)
        np.testing.assert_allclose(tab["nd"][c], nd, rtol=1e-10)
        np.testing.assert_allclose(tab["end_nd"][c], nd[:, 0], rtol=1e-10)


@pytest.mark.parametrize(("n", "seed"), [(30, 0), (61, 1), (200, 2)])
def test_table_matches_brute_force_filters(n: int, seed: int) -> None:
    ends, tab, kmax = _setup(n, seed)
    got = WE.edge_sq_table(ends, tab, kmax)
    ref = _brute_force(ends, tab, kmax)
    assert got.shape == ref.shape == (tab["m"].size, 5, kmax)
    assert np.all(np.isfinite(ref)) and np.all(np.isfinite(got))
    # different linear algebra (QR basis vs pseudo-inverse): agreement to rounding of the
    # largest term per order
    scale = np.max(np.abs(ref), axis=(0, 2), keepdims=True)
    assert np.all(np.abs(got - ref) <= 1e-9 * scale)


def test_edge_choice_same_as_brute_force(monkeypatch) -> None:
    """The chosen edge windows do not change when the brute-force filters compute the table."""
    c = curves.helix(n=200)
    x = c.xyz + np.random.default_rng(4).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    fast = W.choose_windows(c.t, x)
    monkeypatch.setattr(WE, "edge_sq_table", lambda ends, tab, kmax, orders, compiled=False:
                        _brute_force(ends, tab, kmax)[:, list(orders)])
    slow = W.choose_windows(c.t, x)
    assert fast == slow
    assert fast.edge_half_widths != fast.half_widths  # the edge rule did choose something else


@pytest.mark.parametrize("kmax", [3, 17, 40])
def test_sliced_cumulative_norms_are_the_direct_ones(kmax: int) -> None:
    """_edge_tables slices one cached table per candidate (built for max(kmax, 40) samples): the
    same numbers as the norms built for kmax samples."""
    use = ((2, 4), (5, 6), (12, 8), (30, 5))
    tab = WE._edge_tables(use, kmax)
    for c, (me, pe) in enumerate(use):
        w2, d2 = WE._edge_norms(me, pe, WE._edge_reference(me, pe), kmax)
        np.testing.assert_allclose(tab["nw"][c], np.cumsum(w2, axis=1), rtol=1e-13, atol=0)
        np.testing.assert_allclose(tab["nd"][c], np.cumsum(d2, axis=1), rtol=1e-13, atol=1e-300)


def test_blocks_and_rest_cover_every_candidate_once() -> None:
    _, tab, _ = _setup(200, 0)
    blocks, (at, rest_ms, row_e, row_r) = tab["blocks"], tab["rest"]
    assert blocks and at.size
    seen = np.concatenate([b[4] for b in blocks] + [at])
    assert np.array_equal(np.sort(seen), np.arange(tab["m"].size))
    for m0, size, p0, p1, run in blocks:  # (m_e, p_e) in order, references m_e + 2
        assert 2 <= size <= WE.EDGE_BLOCK
        want = [(m, p) for m in range(m0, m0 + size) for p in range(p0, p1 + 1)]
        assert list(zip(tab["m"][run].tolist(), tab["p"][run].tolist(), strict=True)) == want
        assert np.array_equal(tab["mr"][run], tab["m"][run] + 2)
    # the rest's rows: (slot of the half-width among rest_ms) × 7 + degree − 4
    ms = np.array(rest_ms)
    assert np.array_equal(ms[row_e // 7], tab["m"][at]) and np.array_equal(row_e % 7, tab["p"][at] - 4)
    assert np.array_equal(ms[row_r // 7], tab["mr"][at]) and np.array_equal(row_r % 7, tab["p"][at] - 2)


@pytest.mark.parametrize("degrees", [(6,), (4, 5, 6, 7, 8)])
def test_table_of_one_degree_and_short_runs_matches_brute_force(degrees) -> None:
    """Candidate sets of one degree (describe(degree=...)) and of 61 samples (runs of other
    lengths) read the same table as the brute-force filters."""
    n = 61
    c = curves.helix(n=n)
    x = c.xyz + np.random.default_rng(3).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    x = x - x[0]
    kmax = 14
    cands = W._candidates(n, degrees, None)
    use = WE._edge_candidates(cands, kmax, n)
    tab = WE._edge_tables(use, kmax)
    ends = np.concatenate([x, x[::-1]], axis=1)
    got, ref = WE.edge_sq_table(ends, tab, kmax), _brute_force(ends, tab, kmax)
    scale = np.max(np.abs(ref), axis=(0, 2), keepdims=True)
    assert np.all(np.abs(got - ref) <= 1e-9 * scale)


def test_table_keeps_only_a_few_half_widths_fits_alive() -> None:
    """edge_sq_table holds the fits of a run of half-widths (~40 kB each at 200 samples and the
    orders 2-4 that describe() measures) and of the few small ones at once, not a table of all 41
    and copies gathered from it (measured peak 1.46 MB; the one-table version it replaced: 4.0 MB)."""
    ends, tab, kmax = _setup(200, 2)
    WE.edge_sq_table(ends, tab, kmax, (2, 3, 4))  # cached bases built outside the trace
    tracemalloc.start()
    try:
        WE.edge_sq_table(ends, tab, kmax, (2, 3, 4))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= 2e6
