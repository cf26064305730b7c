"""The DTW recursion in plain NumPy, one anti-diagonal at a time (no compiler to wait for).

The cells of one anti-diagonal t = i + j depend only on the two anti-diagonals before it, so each
anti-diagonal is a handful of vectorised NumPy operations: O(P + Q) calls in all. This is the
first-call path of :func:`trajsig.signature.matching.dtw.dtw` (a compiled kernel costs seconds to
compile or load; :mod:`~trajsig.signature.matching.dtw_engine` decides which runs).

It executes the same recursion as the compiled kernel
(:func:`~trajsig.signature.matching.dtw_kernels.dtw_kernel`), operation for operation, so the
two give the same bits: the same local costs (channels summed in order, NaN channels dropped
and the weights renormalised), the same two-cells-per-step horizontal chain of the value
recursion (the second cell k of each pair in a row takes ``D(i, j−2) + (d(i, j−1) + d(i, j))``
as its two-step horizontal candidate), the same step codes (0 diagonal, 1 vertical, 2
horizontal, 3 start; first strict minimum in that order) and the plain three-way minimum when
the start column and path length are tracked (both ends open). Early abandoning reduces to the
final test u ≥ cutoff (local costs are non-negative, so the accumulated cost never decreases
along a path and a row whose minimum reaches the cutoff implies u does).

Storage: every array is *skewed*, ``X[t + 2, i]`` holding cell (i, j = t − i), so an
anti-diagonal is a contiguous row and its neighbours are slices of the two rows before it; the
two leading rows and the cells with j outside 0..Q−1 are padding (``inf``). Memory: up to
seven float64 arrays of (P + Q + 1) × P (16 MB each at 1000 × 1000; the engine sends larger
calls to the compiled kernel). The step codes are not stored: the backtrack works out each
visited cell's code from the finished values.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import as_strided

_PAD = 2  # leading padding rows of the skewed arrays (t − 2 ≥ −2 stays in range)


def band_limits(p_n: int, q_n: int, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (P,) int64: the Sakoe–Chiba band of half-width ``r`` ≥ 0 samples of the
    second sequence around j = i (Q−1)/(P−1) (``r`` < 0: the full matrix), widened so that
    consecutive rows connect — the vectorised form of
    :func:`~trajsig.signature.matching.dtw_kernels.band_nb` (same integers)."""
    if r < 0 or p_n == 1:
        return np.zeros(p_n, np.int64), np.full(p_n, q_n - 1, np.int64)
    eps = 1e-9
    c = np.arange(p_n) * ((q_n - 1) / (p_n - 1))
    near = np.rint(c)
    x = np.minimum(np.maximum(np.ceil(c - r - eps), 0.0), q_n - 1.0)
    y = np.minimum(np.maximum(np.floor(c + r + eps), 0.0), q_n - 1.0)
    lo = np.minimum(x, near).astype(np.int64)
    hi = np.maximum(y, near).astype(np.int64)
    lo[0] = 0
    hi[p_n - 1] = q_n - 1
    # connectivity: row i must reach column lo[i+1] − 1 (diagonal into row i+1's first cell)
    np.maximum(hi[:-1], lo[1:] - 1, out=hi[:-1])
    return lo, hi


def _skewed_costs(a: np.ndarray, b: np.ndarray, w: np.ndarray, metric: int, lo: np.ndarray,
                  hi: np.ndarray) -> np.ndarray:
    """Skewed (P + Q + 1, P) local costs, ``inf`` outside the band and in the padding.

    d(i, j) as the compiled ``row_costs`` computes it, operation for operation: channels summed
    in order (``(w_c · diff) · diff``, or ``w_c · |diff|``), then the root; with a NaN anywhere,
    the channels undefined in either sample are dropped and the sum is scaled by W / W_ij
    (``inf`` when no channel is shared). The second sequence is read through a strided view,
    ``b[t − i]`` at (t, i), over an ``inf``-padded copy, so the costs land in skewed order with
    no scatter.

    Parameters
    ----------
    a, b : ndarray, shape (P, C), (Q, C)
    w : ndarray, shape (C,)
        Channel weights.
    metric : int
        0 l2, 1 l1, 2 squared l2.
    lo, hi : ndarray, shape (P,)
        Band limits.
    """
    p_n, c_n = a.shape
    q_n = b.shape[0]
    n_diag = p_n + q_n - 1
    has_nan = bool(np.isnan(a).any() or np.isnan(b).any())
    dd = np.empty((n_diag + _PAD, p_n))
    dd[:_PAD] = np.inf
    acc = dd[_PAD:]
    acc[...] = 0.0
    wu = np.zeros_like(acc) if has_nan else None
    diff = np.empty_like(acc)
    padded = np.full(p_n - 1 + q_n + p_n, np.inf)
    for c in range(c_n):
        padded[p_n - 1:p_n - 1 + q_n] = b[:, c]
        b_at = as_strided(padded[p_n - 1:], (n_diag, p_n), (8, -8))  # b_at[t, i] = b[t − i, c]
        np.subtract(a[:, c], b_at, out=diff)
        if metric == 1:
            np.abs(diff, out=diff)
            np.multiply(diff, w[c], out=diff)
        else:
            sq = diff * w[c]
            np.multiply(sq, diff, out=diff)
        if has_nan:
            ok = ~np.isnan(diff)
            np.add(acc, diff, out=acc, where=ok)
            np.add(wu, w[c], out=wu, where=ok)
        else:
            acc += diff
    if has_nan:
        wsum = 0.0
        for c in range(w.shape[0]):
            wsum += float(w[c])
        none = wu <= 0.0
        np.multiply(acc, wsum / np.where(none, 1.0, wu), out=acc)
        acc[none] = np.inf
    if metric == 0:
        np.sqrt(acc, out=acc)
    if lo.any() or (hi != q_n - 1).any() or not (w > 0).all():
        # inf outside the band (a window), and in the padding, where a zero weight times the
        # padding's inf gave NaN
        t = np.arange(n_diag)[:, None]
        rows = np.arange(p_n)
        acc[(t < (rows + lo)[None, :]) | (t > (rows + hi)[None, :])] = np.inf
    return dd


def _diagonal_ranges(lo: np.ndarray, hi: np.ndarray, n_diag: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last row i ≥ 1 of the band on each anti-diagonal t (none when first > last)."""
    rows = np.arange(lo.shape[0])
    t = np.arange(n_diag)
    first = np.maximum(np.searchsorted(rows + hi, t, side="left"), 1)
    last = np.searchsorted(rows + lo, t, side="right") - 1
    return first, last


def _first_row(d0: np.ndarray, wd: float, open_begin: bool) -> np.ndarray:
    """D(0, j) for j = 0..hi0 from d(0, j): w₀ d at a start cell, else D(0, j−1) + d (in order)."""
    if open_begin:
        return wd * d0
    head = d0.copy()
    head[0] = wd * head[0]
    return np.cumsum(head)  # sequential: the same sums as the compiled loop


def recursion(a: np.ndarray, b: np.ndarray, w: np.ndarray, metric: int, sym2: bool,
              lo: np.ndarray, hi: np.ndarray, open_begin: bool, open_end: bool, cutoff: float,
              store: bool, track: bool) -> tuple[float, int, int, int, np.ndarray | None]:
    """Accumulated-cost recursion over the band (the arguments of the compiled ``dtw_kernel``).

    Parameters
    ----------
    a, b : ndarray, shape (P, C), (Q, C)
    w : ndarray, shape (C,)
    metric : int
        0 l2, 1 l1, 2 squared l2.
    sym2 : bool
        symmetric2 (diagonal weight 2) instead of symmetric1.
    lo, hi : ndarray, shape (P,)
        Band limits (:func:`band_limits`).
    open_begin, open_end : bool
        Subsequence mode.
    cutoff : float
        u ≥ cutoff gives u = inf.
    store : bool
        Also return the warping path.
    track : bool
        Track start column and path length per cell (the three-way minimum of ``_full_row``).

    Returns
    -------
    (u, j_end, j_start, path_length, path)
        As the compiled kernel (u = inf and −1, −1, 0 when u ≥ cutoff or no finite path), plus
        the (L, 2) int64 path when ``store`` (else None).
    """
    p_n, q_n = a.shape[0], b.shape[0]
    wd = 2.0 if sym2 else 1.0
    with np.errstate(invalid="ignore"):  # a zero weight times the padding's inf (masked)
        dd = _skewed_costs(a, b, w, metric, lo, hi)
    acc = np.full_like(dd, np.inf)
    row0 = np.arange(int(hi[0]) + 1)
    acc[row0 + _PAD, 0] = _first_row(dd[row0 + _PAD, 0], wd, open_begin)
    first, last = _diagonal_ranges(lo, hi, p_n + q_n - 1)
    if track:
        st, ln = _tracked_diagonals(acc, dd, wd, first, last, q_n, open_begin)
    else:
        _lean_diagonals(acc, dd, wd, first, last, lo)
        st = ln = None
    u, j_end = _end_cell(acc, lo, hi, p_n, q_n, open_end, st)
    if not u < cutoff:  # also u = inf
        return np.inf, -1, -1, 0, None
    j_start = length = 0
    if track:
        j_start = int(st[p_n - 1 + j_end + _PAD, p_n - 1])
        length = int(ln[p_n - 1 + j_end + _PAD, p_n - 1])
    path = _backtrack(acc, dd, wd, p_n, j_end, open_begin) if store else None
    return float(u), int(j_end), j_start, length, path


def _lean_diagonals(acc, dd, wd, first, last, lo):
    """Values only, anti-diagonal by anti-diagonal, in ``acc`` (``_lean_row``'s arithmetic).

    The compiled row loop takes cells two at a time from k = j − lo[i] − 1 = 0; the second cell
    of each pair (k odd) takes min(c(i, j−1) + d(i, j), D(i, j−2) + (d(i, j−1) + d(i, j))) as its
    horizontal candidate (c: the cell's min of its diagonal and vertical candidates) instead of
    D(i, j−1) + d(i, j). On anti-diagonal t, k = t − (i + lo[i]) − 1, and k = −1 is the row's
    first cell, which has no horizontal candidate (its left neighbour is ``inf``).
    """
    p_n = acc.shape[1]
    start_t = np.arange(p_n) + lo  # anti-diagonal of each row's first cell
    odd_at = (start_t % 2 == 0, start_t % 2 == 1)  # k = t − start_t − 1 odd, for t even / odd
    cmin = np.full(acc.size, np.inf)  # min(diagonal, vertical) candidate of each cell
    av, dv = acc.ravel(), dd.ravel()
    wdv = (dd * wd).ravel()
    pair = np.full(acc.size, np.inf)  # d(i, j−1) + d(i, j)
    np.add(dv[(_PAD - 1) * p_n:-p_n], dv[_PAD * p_n:], out=pair[_PAD * p_n:])
    tmp = np.empty(p_n)
    tmp2 = np.empty(p_n)
    for t in range(1, first.shape[0]):
        i0, i1 = int(first[t]), int(last[t]) + 1
        if i0 >= i1:
            continue
        at = (t + _PAD) * p_n + i0  # cell (i0, t − i0); its row on anti-diagonal t − 1 / t − 2
        n = i1 - i0
        e = at + n
        up, up2 = at - p_n, at - 2 * p_n
        d = dv[at:e]
        c = cmin[at:e]
        v = av[at:e]
        x, y = tmp[:n], tmp2[:n]
        np.add(av[up2 - 1:e - 2 * p_n - 1], wdv[at:e], out=x)  # diagonal
        np.add(av[up - 1:e - p_n - 1], d, out=c)  # vertical
        np.minimum(x, c, out=c)
        np.add(av[up:e - p_n], d, out=v)  # horizontal
        m = odd_at[t % 2][i0:i1]
        if start_t[i1 - 1] == t:  # the row's first cell: k = −1, not a pair's second cell
            m = m.copy()
            m[-1] = False
        np.add(cmin[up:e - p_n], d, out=x)
        np.add(av[up2:e - 2 * p_n], pair[at:e], out=y)
        np.minimum(x, y, out=x)
        np.copyto(v, x, where=m)  # the two-step horizontal candidate of the pairs' second cells
        np.minimum(c, v, out=v)


def _code(diag: float, vert: float, horiz: float) -> int:
    """Step code: first strict minimum in the order diagonal, vertical, horizontal (3: none)."""
    if horiz < min(diag, vert):
        return 2
    if vert < diag:
        return 1
    return 0 if diag < np.inf else 3


def _tracked_diagonals(acc, dd, wd, first, last, q_n, open_begin):
    """Three-way minimum with start column and path length per cell (``_full_row``)."""
    st = np.zeros(acc.shape, np.int64)
    ln = np.zeros(acc.shape, np.int64)
    j0 = np.arange(q_n)
    st[_PAD + j0, 0] = j0 if open_begin else 0
    ln[_PAD + j0, 0] = 1 if open_begin else j0 + 1
    for t in range(1, first.shape[0]):
        i0, i1 = int(first[t]), int(last[t]) + 1
        if i0 >= i1:
            continue
        s = t + _PAD
        d = dd[s, i0:i1]
        diag = acc[s - 2, i0 - 1:i1 - 1] + wd * d
        vert = acc[s - 1, i0 - 1:i1 - 1] + d
        horiz = acc[s - 1, i0:i1] + d
        acc[s, i0:i1] = np.minimum(np.minimum(diag, vert), horiz)
        from_diag = (diag <= vert) & (diag <= horiz)  # the codes of _code, vectorised
        from_vert = ~from_diag & (vert <= horiz)
        for src, step in ((st, 0), (ln, 1)):
            src[s, i0:i1] = np.where(from_diag, src[s - 2, i0 - 1:i1 - 1],
                                     np.where(from_vert, src[s - 1, i0 - 1:i1 - 1],
                                              src[s - 1, i0:i1])) + step
    return st, ln


def _end_cell(acc, lo, hi, p_n, q_n, open_end, st):
    """(u, j_end): the last cell, or with ``open_end`` the first cell of the last row with the
    smallest u / (P + Q') (``inf`` cells skipped; −1 when every cell is infinite)."""
    if not open_end:
        return acc[p_n - 1 + q_n - 1 + _PAD, p_n - 1], q_n - 1
    js = np.arange(lo[p_n - 1], hi[p_n - 1] + 1)
    u_row = acc[p_n - 1 + js + _PAD, p_n - 1]
    starts = 0 if st is None else st[p_n - 1 + js + _PAD, p_n - 1]
    ratio = np.where(u_row < np.inf, u_row / (p_n + js - starts + 1), np.inf)
    k = int(np.argmin(ratio))
    if not ratio[k] < np.inf:
        return np.inf, -1
    return u_row[k], int(js[k])


def _backtrack(acc, dd, wd, p_n, j_end, open_begin):
    """Warping path (L, 2) int64 from the start cell to (P − 1, ``j_end``): the compiled
    ``backtrack``'s walk, with each visited cell's step code worked out from the finished
    values (``_dirs_row``'s rule; row 0: a start cell, else horizontal)."""
    av = acc.ravel()
    dv = dd.ravel()
    out = []
    i, j = p_n - 1, j_end
    while True:
        out.append((i, j))
        if i == 0:
            if open_begin or j == 0:
                break
            j -= 1
            continue
        at = (i + j + _PAD) * p_n + i
        d = dv.item(at)
        k = _code(av.item(at - 2 * p_n - 1) + wd * d, av.item(at - p_n - 1) + d, av.item(at - p_n) + d)
        if k == 0:
            i -= 1
            j -= 1
        elif k == 1:
            i -= 1
        else:
            j -= 1
    return np.array(out[::-1], np.int64).reshape(-1, 2)
