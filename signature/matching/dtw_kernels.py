"""Compiled (numba) kernels of the DTW recursion (Wu & Li 2010, Eq. 15; conventions in
:mod:`trajsig.signature.matching.dtw`).

Public kernels, shared by :mod:`~trajsig.signature.matching.dtw` and
:mod:`~trajsig.signature.matching.dtw_search`:

- :func:`row_costs` — local costs d(i, j) of one row of the band;
- :func:`dtw_kernel` — the accumulated-cost recursion (values only, or with step codes for the
  path, or with start/length tracking for open ends), with early abandoning;
- :func:`backtrack` — the warping path from the stored step codes;
- :func:`band_nb` — the Sakoe–Chiba band limits.

Step codes stored per band cell: 0 diagonal, 1 vertical (from row i−1), 2 horizontal (from
column j−1), 3 start of the path. The recursions compare with ``min`` (branch-free) where only
values are needed and with strict ``<`` in the order diagonal, vertical, horizontal where the step
is recorded, so ties prefer the diagonal, then the vertical step.
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit


@lazy_jit(min_size=0, cache=True, fastmath=False)
def row_costs(a, bt, i, j0, j1, w, wsum, metric, has_nan, out):  # pragma: no cover - compiled
    """Local costs of row ``i``: ``out[j] = d(i, j)`` for j in j0..j1.

    Parameters
    ----------
    a : ndarray, shape (P, C)
        The first sequence (float64, C-contiguous).
    bt : ndarray, shape (C, Q)
        The second sequence *transposed* (channel-major, C-contiguous: :func:`transposed`), so
        that the loop over j reads each channel with unit stride and vectorises.
    i, j0, j1 : int
        Row of ``a`` and the inclusive column range of ``b``.
    w : ndarray, shape (C,)
        Channel weights; ``wsum`` is their sum.
    metric : int
        0 = l2, 1 = l1, 2 = squared l2.
    has_nan : bool
        Whether either sequence holds a NaN (then channels undefined in either sample are dropped
        and the weights renormalised; no shared channel gives ``inf``).
    out : ndarray, shape (≥ Q,)
        Receives the costs (units of the sequences, squared for metric 2).
    """
    c_n = a.shape[1]
    # Views from j0 and loops from 0: the indices are then provably non-negative, numba drops its
    # negative-index wraparound and LLVM vectorises the loops (about 6x faster than indexing
    # from j0 = lo[i], an unknown sign).
    n = j1 - j0 + 1
    o = out[j0:j1 + 1]
    if not has_nan:
        for j in range(n):
            o[j] = 0.0
        for c in range(c_n):  # channel by channel, unit stride over j (vectorises)
            ac = a[i, c]
            wc = w[c]
            bc = bt[c, j0:j1 + 1]
            if metric == 1:
                for j in range(n):
                    o[j] += wc * abs(ac - bc[j])
            else:
                for j in range(n):
                    diff = ac - bc[j]
                    o[j] += wc * diff * diff
        if metric == 0:
            for j in range(n):
                o[j] = math.sqrt(o[j])
        return
    for j in range(j0, j1 + 1):
        out[j] = cell_cost(a, i, bt, j, w, wsum, metric)


@lazy_jit(min_size=0, cache=True, fastmath=False, inline="always")  # per cell: a call would cost 2x
def cell_cost(a, i, bt, j, w, wsum, metric):  # pragma: no cover - compiled
    """d(i, j) of one cell with NaN channels dropped and the weights renormalised (``inf`` when
    the samples share no finite channel); ``bt`` is the second sequence transposed (C, Q)."""
    acc = 0.0
    wu = 0.0
    for c in range(a.shape[1]):
        x = a[i, c]
        y = bt[c, j]
        if math.isnan(x) or math.isnan(y):
            continue
        wu += w[c]
        diff = x - y
        if metric == 1:
            acc += w[c] * abs(diff)
        else:
            acc += w[c] * diff * diff
    if wu <= 0.0:
        return np.inf
    acc *= wsum / wu
    return math.sqrt(acc) if metric == 0 else acc


@lazy_jit(min_size=0, cache=True)
def transposed(b):  # pragma: no cover - compiled
    """(C, Q) C-contiguous copy of ``b`` (Q, C): channel-major, for :func:`row_costs`."""
    q_n, c_n = b.shape
    bt = np.empty((c_n, q_n))
    for j in range(q_n):
        for c in range(c_n):
            bt[c, j] = b[j, c]
    return bt


@lazy_jit(min_size=0, cache=True)
def _any_nan(x):  # pragma: no cover - compiled
    for i in range(x.shape[0]):
        for c in range(x.shape[1]):
            if math.isnan(x[i, c]):
                return True
    return False


@lazy_jit(min_size=0, cache=True)
def _first_row(cur, dbuf, lo0, hi0, wd, open_begin, store, dirs, track, cur_st, cur_ln):  # pragma: no cover
    """Row 0: D(0, j) = w₀ d(0, j) at a start cell, else D(0, j−1) + d(0, j); returns its minimum."""
    rmin = np.inf
    for j in range(lo0, hi0 + 1):
        d = dbuf[j]
        if open_begin or j == 0:
            v = wd * d
            if track:
                cur_st[j] = j
                cur_ln[j] = 1
            if store:
                dirs[j - lo0] = 3
        else:
            v = cur[j - 1] + d
            if track:
                cur_st[j] = cur_st[j - 1]
                cur_ln[j] = cur_ln[j - 1] + 1
            if store:
                dirs[j - lo0] = 2
        cur[j] = v
        rmin = min(rmin, v)
    return rmin


@lazy_jit(min_size=0, cache=True)
def _lean_row(prev, cur, dbuf, lo_i, hi_i, wd):  # pragma: no cover - compiled
    """One row of the recursion, values only (branch-free minima); returns the row minimum.

    Cells lo_i+1..hi_i are read through views indexed from 0 (no negative-index wraparound;
    see :func:`row_costs`).
    """
    d = dbuf[lo_i]
    best = prev[lo_i] + d
    if lo_i > 0:
        best = min(best, prev[lo_i - 1] + wd * d)
    cur[lo_i] = best
    left = best
    rmin = best
    n = hi_i - lo_i
    pm = prev[lo_i:hi_i]  # D(i−1, j−1) for j = lo_i+1 .. hi_i
    pc = prev[lo_i + 1:hi_i + 1]  # D(i−1, j)
    dv = dbuf[lo_i + 1:hi_i + 1]
    cv = cur[lo_i + 1:hi_i + 1]
    k = 0
    # two cells per step: the second one's horizontal candidate left + (d1 + d2) does not wait
    # for the first cell, which halves the latency of the sequential chain through ``left``
    while k + 1 < n:
        d1 = dv[k]
        d2 = dv[k + 1]
        c1 = min(pm[k] + wd * d1, pc[k] + d1)
        c2 = min(pm[k + 1] + wd * d2, pc[k + 1] + d2)
        b1 = min(c1, left + d1)
        b2 = min(min(c2, c1 + d2), left + (d1 + d2))
        cv[k] = b1
        cv[k + 1] = b2
        left = b2
        rmin = min(rmin, min(b1, b2))
        k += 2
    if k < n:
        d = dv[k]
        best = min(min(pm[k] + wd * d, pc[k] + d), left + d)
        cv[k] = best
        rmin = min(rmin, best)
    return rmin


@lazy_jit(min_size=0, cache=True)
def _dirs_row(prev, cur, dbuf, lo_i, hi_i, wd, dirs, off):  # pragma: no cover - compiled
    """Step codes of a row already computed by :func:`_lean_row`, written to ``dirs[off + j − lo_i]``.

    The candidates are recomputed from the finished rows (no sequential dependency, so the loop
    vectorises) and the code is the first strict minimum in the order diagonal, vertical,
    horizontal (3 when every candidate is infinite), as in :func:`_full_row`.
    """
    inf = np.inf
    d = dbuf[lo_i]
    diag = prev[lo_i - 1] + wd * d if lo_i > 0 else inf
    vert = prev[lo_i] + d
    dirs[off] = 1 if vert < diag else (0 if diag < inf else 3)
    n = hi_i - lo_i
    pm = prev[lo_i:hi_i]
    pc = prev[lo_i + 1:hi_i + 1]
    cm = cur[lo_i:hi_i]
    dv = dbuf[lo_i + 1:hi_i + 1]
    dd = dirs[off + 1:off + 1 + n]
    for k in range(n):
        d = dv[k]
        diag = pm[k] + wd * d
        vert = pc[k] + d
        horiz = cm[k] + d
        dd[k] = 2 if horiz < min(diag, vert) else (1 if vert < diag else (0 if diag < inf else 3))


@lazy_jit(min_size=0, cache=True)
def _full_row(prev, cur, dbuf, lo_i, hi_i, wd, store, dirs, off, track, prev_st, cur_st,
              prev_ln, cur_ln):  # pragma: no cover - compiled
    """One row recording the step into each cell (``dirs[off + j − lo_i]``) and/or the start
    column and path length (``track``); returns the row minimum."""
    rmin = np.inf
    for j in range(lo_i, hi_i + 1):
        d = dbuf[j]
        best = np.inf
        k = 3
        if j > 0:
            v = prev[j - 1] + wd * d
            if v < best:
                best = v
                k = 0
        v = prev[j] + d
        if v < best:
            best = v
            k = 1
        if j > lo_i:
            v = cur[j - 1] + d
            if v < best:
                best = v
                k = 2
        cur[j] = best
        rmin = min(rmin, best)
        if store:
            dirs[off + j - lo_i] = k
        if track:
            if k == 0:
                cur_st[j] = prev_st[j - 1]
                cur_ln[j] = prev_ln[j - 1] + 1
            elif k == 1:
                cur_st[j] = prev_st[j]
                cur_ln[j] = prev_ln[j] + 1
            elif k == 2:
                cur_st[j] = cur_st[j - 1]
                cur_ln[j] = cur_ln[j - 1] + 1
    return rmin


@lazy_jit(min_size=0, cache=True)
def _end_cell(cur, cur_st, lo_last, hi_last, p_n, q_n, open_end, track):  # pragma: no cover
    """(u, j_end): the last cell, or with ``open_end`` the one of the last row with the smallest
    u / (P + Q')."""
    if not open_end:
        return cur[q_n - 1], q_n - 1
    j_end = -1
    u = np.inf
    best_ratio = np.inf
    for j in range(lo_last, hi_last + 1):
        if cur[j] == np.inf:
            continue
        st = cur_st[j] if track else 0
        ratio = cur[j] / (p_n + j - st + 1)
        if ratio < best_ratio:
            best_ratio = ratio
            j_end = j
            u = cur[j]
    return u, j_end


@lazy_jit(min_size=0, cache=True, fastmath=False, nogil=True)
def dtw_kernel(a, b, w, metric, sym2, lo, hi, open_begin, open_end, cutoff,
               store, dirs, offs, track, tail):  # pragma: no cover - compiled
    """Accumulated-cost recursion over the band rows ``lo[i]..hi[i]``.

    Parameters
    ----------
    a, b : ndarray, shape (P, C), (Q, C)
    w : ndarray, shape (C,)
        Channel weights.
    metric : int
        0 l2, 1 l1, 2 squared l2.
    sym2 : bool
        symmetric2 (diagonal weight 2) instead of symmetric1.
    lo, hi : ndarray, shape (P,)
        Band limits (:func:`band_nb`).
    open_begin, open_end : bool
        Subsequence mode.
    cutoff : float
        Abandon (return u = inf) as soon as the smallest cell of row i plus ``tail[i + 1]``
        reaches it; ``tail`` (P+1,) holds lower bounds of the cost still to come after each row,
        or has length 1 to mean zeros.
    store : bool
        Write the step code into each cell ``i, j`` at ``dirs[offs[i] + j − lo[i]]``.
    track : bool
        Track start column and path length per cell (open ends; path length without a path).

    Returns
    -------
    (u, j_end, j_start, path_length)
        u = inf (and −1, −1, 0) when abandoned or when no finite path exists; j_start and
        path_length are 0 unless ``track``.
    """
    p_n = a.shape[0]
    q_n = b.shape[0]
    has_nan = _any_nan(a) or _any_nan(b)
    bt = transposed(b)
    wsum = 0.0
    for c in range(w.shape[0]):
        wsum += w[c]
    wd = 2.0 if sym2 else 1.0
    inf = np.inf
    prev = np.full(q_n, inf)
    cur = np.full(q_n, inf)
    dbuf = np.empty(q_n)
    n_tr = q_n if track else 1
    prev_st = np.zeros(n_tr, np.int64)
    cur_st = np.zeros(n_tr, np.int64)
    prev_ln = np.zeros(n_tr, np.int64)
    cur_ln = np.zeros(n_tr, np.int64)
    use_tail = tail.shape[0] > p_n

    row_costs(a, bt, 0, lo[0], hi[0], w, wsum, metric, has_nan, dbuf)
    rmin = _first_row(cur, dbuf, lo[0], hi[0], wd, open_begin, store, dirs, track, cur_st, cur_ln)
    if rmin == inf or rmin + (tail[1] if use_tail else 0.0) >= cutoff:
        return inf, -1, -1, 0
    for i in range(1, p_n):
        prev, cur = cur, prev
        if track:
            prev_st, cur_st = cur_st, prev_st
            prev_ln, cur_ln = cur_ln, prev_ln
        if i >= 2:  # clear the stale cells (row i−2) of the new current row
            for j in range(lo[i - 2], hi[i - 2] + 1):
                cur[j] = inf
        row_costs(a, bt, i, lo[i], hi[i], w, wsum, metric, has_nan, dbuf)
        if not track:
            rmin = _lean_row(prev, cur, dbuf, lo[i], hi[i], wd)
            if store:
                _dirs_row(prev, cur, dbuf, lo[i], hi[i], wd, dirs, offs[i])
        else:
            rmin = _full_row(prev, cur, dbuf, lo[i], hi[i], wd, store, dirs, offs[i] if store else 0,
                             track, prev_st, cur_st, prev_ln, cur_ln)
        if rmin == inf or rmin + (tail[i + 1] if use_tail else 0.0) >= cutoff:
            return inf, -1, -1, 0
    u, j_end = _end_cell(cur, cur_st, lo[p_n - 1], hi[p_n - 1], p_n, q_n, open_end, track)
    if u == inf or u >= cutoff:
        return inf, -1, -1, 0
    if track:
        return u, j_end, cur_st[j_end], cur_ln[j_end]
    return u, j_end, 0, 0


@lazy_jit(min_size=0, cache=True, nogil=True)
def backtrack(dirs, offs, lo, p_n, j_end):  # pragma: no cover - compiled
    """Warping path (L, 2) int64 of (i, j) from the start cell to (p_n − 1, j_end), read from the
    step codes stored by :func:`dtw_kernel`."""
    out = np.empty((p_n + j_end + 2, 2), np.int64)
    n = 0
    i = p_n - 1
    j = j_end
    while True:
        out[n, 0] = i
        out[n, 1] = j
        n += 1
        k = dirs[offs[i] + j - lo[i]]
        if k == 3:
            break
        if k == 0:
            i -= 1
            j -= 1
        elif k == 1:
            i -= 1
        else:
            j -= 1
    return out[:n][::-1].copy()


@lazy_jit(min_size=0, cache=True)
def band_nb(p_n, q_n, r, lo, hi):  # pragma: no cover - compiled
    """Fill ``lo``, ``hi`` (P,) with the Sakoe–Chiba band of half-width ``r`` ≥ 0 samples of the
    second sequence around j = i (Q−1)/(P−1) (``r`` < 0: the full matrix), widened so that
    consecutive rows connect."""
    if r < 0 or p_n == 1:
        for i in range(p_n):
            lo[i] = 0
            hi[i] = q_n - 1
        return
    eps = 1e-9
    slope = (q_n - 1) / (p_n - 1)
    for i in range(p_n):
        c = i * slope
        near = np.rint(c)
        x = min(max(math.ceil(c - r - eps), 0.0), q_n - 1.0)
        y = min(max(math.floor(c + r + eps), 0.0), q_n - 1.0)
        lo[i] = np.int64(min(x, near))
        hi[i] = np.int64(max(y, near))
    lo[0] = 0
    hi[p_n - 1] = q_n - 1
    # connectivity: row i must reach column lo[i+1] − 1 (diagonal into row i+1's first cell)
    for i in range(p_n - 1):
        if hi[i] < lo[i + 1] - 1:
            hi[i] = lo[i + 1] - 1
