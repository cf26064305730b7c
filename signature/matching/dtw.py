"""Dynamic time warping between multichannel sequences (Wu & Li 2010, Section 5, Eq. 15).

The local cost between sample i of ``a`` (P, C) and sample j of ``b`` (Q, C) is

    d(i, j) = ( Σ_c w_c |a_ic − b_jc|^p · W / W_ij )^(1/p)

over the channels c where *both* values are finite, with W = Σ_c w_c and W_ij the sum of the
weights of the channels used (NaN channels are dropped and the weights renormalised; SIGNATURE_MATH
§8). ``metric="l2"`` is p = 2, ``"l1"`` is p = 1, ``"sqeuclidean"`` is the squared L2 cost
(no root; the cost that dtaidistance accumulates). A pair of samples with no channel finite in
both has infinite cost (the path avoids it).

Step patterns (D = accumulated cost, u = D at the end of the path):

- ``symmetric1``: D(i,j) = d(i,j) + min(D(i−1,j), D(i,j−1), D(i−1,j−1)), D(0,0) = d(0,0). Every
  path cell has weight 1; the path length L lies in [max(P,Q), P+Q−1]. ``normalized`` = u / L,
  the mean local cost along the path. ū = 2u/(P+Q) equals that mean when L = (P+Q)/2 (a diagonal
  path between equal lengths) and over-estimates it for paths with many horizontal/vertical steps.
- ``symmetric2`` (default): D(i,j) = min(D(i−1,j) + d, D(i,j−1) + d, D(i−1,j−1) + 2d),
  D(0,0) = 2 d(0,0). The weights along *every* path sum to exactly P+Q, so ``normalized`` =
  u/(P+Q) is a true weighted mean of the local cost and ū = 2u/(P+Q) = 2 × normalized.

ū = 2u/(P+Q) is the paper's average DTW distance (Eq. 15) whatever the step pattern.

Window: a Sakoe–Chiba band of half-width ``window`` (in samples of ``b``) around the rescaled
diagonal j = i (Q−1)/(P−1), widened where needed so the band stays connected; ``window=0`` with
P = Q is the diagonal (no warping).

Open ends (subsequence DTW, for a partial trajectory ``a`` inside a longer reference ``b``):
``open_begin`` lets the path start at any (0, j) (D(0, j) = w₀ d(0, j)); ``open_end`` lets it end
at any (P−1, j), choosing the end with the smallest ū. With open ends Q in ū and ``normalized``
is the matched span of ``b``, Q' = b_end − b_start + 1 (for symmetric2 the path weights then sum
to P+Q'). The start is chosen by the recursion (smallest accumulated u), which with symmetric2
slightly favours short spans.

Kernels are compiled with numba (``cache=True``); ties prefer the diagonal, then the vertical
(i−1) step, then the horizontal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from trajsig.signature.errors import InputError

STEPS = ("symmetric1", "symmetric2")
METRICS = ("l2", "l1", "sqeuclidean")

_DIR_DIAG, _DIR_UP, _DIR_LEFT, _DIR_START = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class DTWResult:
    """Result of :func:`dtw`.

    Attributes:
        u: accumulated cost along the optimal path (units of the local cost).
        ubar: 2u/(P+Q) — the paper's Eq. 15 (Q → matched span Q' with open ends).
        normalized: u/(P+Q) for symmetric2 (weighted mean local cost); u/path_length for
            symmetric1 (mean local cost along the path).
        path_length: number of cells (i, j) on the optimal path.
        path: (L, 2) int64 array of (i, j) from the start to the end of the path, or None when
            ``return_path=False``.
        n_a, n_b: P and Q.
        b_start, b_end: first and last sample of ``b`` on the path (0 and Q−1 without open ends).
        step, metric, window: the settings used.
    """

    u: float
    ubar: float
    normalized: float
    path_length: int
    path: np.ndarray | None
    n_a: int
    n_b: int
    b_start: int
    b_end: int
    step: str
    metric: str
    window: int | None

    def to_dict(self, include_path: bool = False) -> dict:
        """JSON-friendly dict (the path as a list of [i, j] pairs when ``include_path``)."""
        d = {
            "u": self.u, "ubar": self.ubar, "normalized": self.normalized,
            "path_length": self.path_length, "n_a": self.n_a, "n_b": self.n_b,
            "b_start": self.b_start, "b_end": self.b_end, "step": self.step,
            "metric": self.metric, "window": self.window,
        }
        if include_path and self.path is not None:
            d["path"] = self.path.tolist()
        return d


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------

@nb.njit(cache=True, fastmath=False, inline="always")
def _row_costs(a, b, i, j0, j1, w, wsum, metric, has_nan, out):  # pragma: no cover - compiled
    """out[j] = d(i, j) for j in j0..j1 (see module docstring); metric 0 = l2, 1 = l1, 2 = sq."""
    c_n = a.shape[1]
    if not has_nan:
        if metric == 1 and c_n == 4:
            a0, a1, a2, a3 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
            for j in range(j0, j1 + 1):
                out[j] = (w0 * abs(a0 - b[j, 0]) + w1 * abs(a1 - b[j, 1]) + w2 * abs(a2 - b[j, 2])
                          + w3 * abs(a3 - b[j, 3]))
        elif metric == 1:
            for j in range(j0, j1 + 1):
                acc = 0.0
                for c in range(c_n):
                    acc += w[c] * abs(a[i, c] - b[j, c])
                out[j] = acc
        elif c_n == 4:  # the signature case, unrolled so that the loop over j vectorises
            a0, a1, a2, a3 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
            for j in range(j0, j1 + 1):
                d0 = a0 - b[j, 0]
                d1 = a1 - b[j, 1]
                d2 = a2 - b[j, 2]
                d3 = a3 - b[j, 3]
                out[j] = w0 * d0 * d0 + w1 * d1 * d1 + w2 * d2 * d2 + w3 * d3 * d3
        else:
            for j in range(j0, j1 + 1):
                acc = 0.0
                for c in range(c_n):
                    diff = a[i, c] - b[j, c]
                    acc += w[c] * diff * diff
                out[j] = acc
        if metric == 0:
            for j in range(j0, j1 + 1):
                out[j] = math.sqrt(out[j])
        return
    for j in range(j0, j1 + 1):
        acc = 0.0
        wu = 0.0
        for c in range(c_n):
            x = a[i, c]
            y = b[j, c]
            if math.isnan(x) or math.isnan(y):
                continue
            wu += w[c]
            diff = x - y
            if metric == 1:
                acc += w[c] * abs(diff)
            else:
                acc += w[c] * diff * diff
        if wu <= 0.0:
            out[j] = np.inf
            continue
        acc *= wsum / wu
        out[j] = math.sqrt(acc) if metric == 0 else acc


@nb.njit(cache=True, fastmath=False)
def _dtw_kernel(a, b, w, metric, sym2, lo, hi, open_begin, open_end, cutoff,
                store, dirs, offs, track, tail):  # pragma: no cover - compiled
    """Accumulated-cost recursion over the band rows ``lo[i]..hi[i]``.

    Returns (u, j_end, j_start, path_length); u = inf when abandoned (the smallest cell of row
    i plus ``tail[i + 1]`` ≥ ``cutoff``, where ``tail`` (P+1,) holds lower bounds of the cost
    still to come after each row — or has length 1 to mean zeros) or when no finite path
    exists. When ``store``, ``dirs[offs[i] + j - lo[i]]`` receives the step into (i, j).
    When ``track``, start column and path length are tracked per cell (needed for open ends,
    and for the path length without a stored path).
    """
    p_n = a.shape[0]
    q_n = b.shape[0]
    has_nan = False
    for i in range(p_n):
        for c in range(a.shape[1]):
            if math.isnan(a[i, c]):
                has_nan = True
    for j in range(q_n):
        for c in range(b.shape[1]):
            if math.isnan(b[j, c]):
                has_nan = True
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

    # row 0
    rmin = inf
    _row_costs(a, b, 0, lo[0], hi[0], w, wsum, metric, has_nan, dbuf)
    for j in range(lo[0], hi[0] + 1):
        d = dbuf[j]
        if open_begin or j == 0:
            v = wd * d
            if track:
                cur_st[j] = j
                cur_ln[j] = 1
            if store:
                dirs[offs[0] + j - lo[0]] = 3
        else:
            v = cur[j - 1] + d
            if track:
                cur_st[j] = cur_st[j - 1]
                cur_ln[j] = cur_ln[j - 1] + 1
            if store:
                dirs[offs[0] + j - lo[0]] = 2
        cur[j] = v
        if v < rmin:
            rmin = v
    use_tail = tail.shape[0] > p_n
    if rmin == inf or rmin + (tail[1] if use_tail else 0.0) >= cutoff:
        return inf, -1, -1, 0

    for i in range(1, p_n):
        # swap rows; clear the stale cells (row i-2) of the new current row
        tmp = prev
        prev = cur
        cur = tmp
        if track:
            tmp_i = prev_st
            prev_st = cur_st
            cur_st = tmp_i
            tmp_i = prev_ln
            prev_ln = cur_ln
            cur_ln = tmp_i
        if i >= 2:
            for j in range(lo[i - 2], hi[i - 2] + 1):
                cur[j] = inf
        lo_i = lo[i]
        hi_i = hi[i]
        _row_costs(a, b, i, lo_i, hi_i, w, wsum, metric, has_nan, dbuf)
        if not store and not track:
            # lean recursion: values only
            d = dbuf[lo_i]
            up = prev[lo_i]
            best = up + d
            if lo_i > 0:
                v = prev[lo_i - 1] + wd * d
                if v < best:
                    best = v
            cur[lo_i] = best
            left = best
            diag = up
            rmin = best
            for j in range(lo_i + 1, hi_i + 1):
                d = dbuf[j]
                up = prev[j]
                best = diag + wd * d
                v = up + d
                if v < best:
                    best = v
                v = left + d
                if v < best:
                    best = v
                cur[j] = best
                left = best
                diag = up
                if best < rmin:
                    rmin = best
        else:
            rmin = inf
            for j in range(lo_i, hi_i + 1):
                d = dbuf[j]
                best = inf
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
                if best < rmin:
                    rmin = best
                if store:
                    dirs[offs[i] + j - lo_i] = k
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
        if rmin == inf or rmin + (tail[i + 1] if use_tail else 0.0) >= cutoff:
            return inf, -1, -1, 0

    if not open_end:
        j_end = q_n - 1
        u = cur[j_end]
    else:
        j_end = -1
        u = inf
        best_ratio = inf
        for j in range(lo[p_n - 1], hi[p_n - 1] + 1):
            if cur[j] == inf:
                continue
            st = cur_st[j] if track else 0
            ratio = cur[j] / (p_n + j - st + 1)
            if ratio < best_ratio:
                best_ratio = ratio
                j_end = j
                u = cur[j]
    if u == inf or u >= cutoff:
        return inf, -1, -1, 0
    if track:
        return u, j_end, cur_st[j_end], cur_ln[j_end]
    return u, j_end, 0, 0


@nb.njit(cache=True)
def _backtrack(dirs, offs, lo, p_n, j_end):  # pragma: no cover - compiled
    """Path (L, 2) from the start cell to (p_n − 1, j_end) using the stored step codes."""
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


# --------------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------------

def as_sequence(x: np.ndarray, name: str) -> np.ndarray:
    """A (N, C) C-contiguous float64 copy of ``x`` ((N,) becomes (N, 1)), validated.

    Raises InputError for an empty sequence, ±inf values, or a sample with no finite channel.
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InputError(f"{name}: expected a (N, C) array, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name}: empty sequence (shape {arr.shape})")
    if np.isinf(arr).any():
        raise InputError(f"{name}: contains infinite values")
    empty = np.isnan(arr).all(axis=1)
    if empty.any():
        raise InputError(f"{name}: sample {int(np.flatnonzero(empty)[0])} has no finite channel")
    return np.ascontiguousarray(arr)


@nb.njit(cache=True)
def band_nb(p_n, q_n, r, lo, hi):  # pragma: no cover - compiled
    """Fill lo, hi (P,) with the Sakoe–Chiba band of half-width r ≥ 0 (r < 0: full matrix)."""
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


def band(p_n: int, q_n: int, window: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Per-row column limits (lo, hi), each (P,) int64, of the Sakoe–Chiba band.

    Half-width ``window`` (samples of the second sequence) around j = i (Q−1)/(P−1); ``None``
    is the full matrix. A row narrower than one sample keeps its nearest cell, and rows are
    widened where needed so that consecutive rows connect.
    """
    if window is not None and (int(window) != window or window < 0):
        raise InputError(f"window must be a non-negative integer number of samples, got {window!r}")
    lo = np.empty(p_n, np.int64)
    hi = np.empty(p_n, np.int64)
    band_nb(p_n, q_n, -1.0 if window is None else float(window), lo, hi)
    return lo, hi


def _codes(step: str, metric: str) -> tuple[bool, int]:
    if step not in STEPS:
        raise InputError(f"step must be one of {', '.join(STEPS)}, got {step!r}")
    if metric not in METRICS:
        raise InputError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
    return step == "symmetric2", METRICS.index(metric)


def _weights(weights: np.ndarray | None, c_n: int) -> np.ndarray:
    if weights is None:
        return np.ones(c_n)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape[0] != c_n:
        raise InputError(f"weights: expected {c_n} values, got {w.shape[0]}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise InputError("weights must be finite, non-negative and not all zero")
    return np.ascontiguousarray(w)


def _prepare(a, b, step, metric, window, open_begin, open_end, weights):
    a = as_sequence(a, "a")
    b = as_sequence(b, "b")
    if a.shape[1] != b.shape[1]:
        raise InputError(f"a has {a.shape[1]} channels but b has {b.shape[1]}")
    sym2, mcode = _codes(step, metric)
    if window is not None and (open_begin or open_end):
        raise InputError("a window cannot be combined with open_begin/open_end (subsequence mode)")
    lo, hi = band(a.shape[0], b.shape[0], window)
    return a, b, sym2, mcode, lo, hi, _weights(weights, a.shape[1])


_DUMMY_I8 = np.zeros(1, np.int8)
_DUMMY_I64 = np.zeros(1, np.int64)
_NO_TAIL = np.zeros(1)


def dtw_distance(a: np.ndarray, b: np.ndarray, *, step: str = "symmetric2", window: int | None = None,
                 open_begin: bool = False, open_end: bool = False, metric: str = "l2",
                 weights: np.ndarray | None = None, cutoff: float = np.inf) -> float:
    """Accumulated DTW cost u only (the fast path: two rows of memory, no path).

    Args are as in :func:`dtw`; ``cutoff`` abandons early and returns ``inf`` as soon as u
    cannot stay below it (used by nearest-neighbour search). Also ``inf`` (no error) when no
    finite-cost alignment exists.
    """
    a, b, sym2, mcode, lo, hi, w = _prepare(a, b, step, metric, window, open_begin, open_end, weights)
    track = bool(open_begin and open_end)
    u, _, _, _ = _dtw_kernel(a, b, w, mcode, sym2, lo, hi, bool(open_begin), bool(open_end),
                             float(cutoff), False, _DUMMY_I8, _DUMMY_I64, track, _NO_TAIL)
    return float(u)


def dtw(a: np.ndarray, b: np.ndarray, *, step: str = "symmetric2", window: int | None = None,
        open_begin: bool = False, open_end: bool = False, return_path: bool = True,
        metric: str = "l2", weights: np.ndarray | None = None) -> DTWResult:
    """DTW between ``a`` (P, C) and ``b`` (Q, C) (see the module docstring for the cost).

    Args:
        a, b: sequences, float, NaN where a channel is undefined ((N,) is one channel).
        step: ``"symmetric2"`` (default) or ``"symmetric1"``.
        window: Sakoe–Chiba half-width in samples of ``b`` around the rescaled diagonal, or None.
        open_begin, open_end: subsequence mode (``a`` the partial query, ``b`` the reference).
        return_path: also backtrack the warping path (memory: one byte per band cell).
        metric: ``"l2"`` (default), ``"l1"`` or ``"sqeuclidean"``.
        weights: (C,) non-negative channel weights (default all 1).

    Raises:
        InputError: bad shapes, infinite values, a sample with no finite channel, bad options,
            or no finite-cost alignment.
    """
    a, b, sym2, mcode, lo, hi, w = _prepare(a, b, step, metric, window, open_begin, open_end, weights)
    p_n, q_n = a.shape[0], b.shape[0]
    if return_path:
        widths = hi - lo + 1
        offs = np.zeros(p_n, np.int64)
        np.cumsum(widths[:-1], out=offs[1:])
        dirs = np.empty(int(widths.sum()), np.int8)
        track = bool(open_begin and open_end)
        u, j_end, j_start, length = _dtw_kernel(a, b, w, mcode, sym2, lo, hi, bool(open_begin),
                                                bool(open_end), np.inf, True, dirs, offs, track,
                                                _NO_TAIL)
    else:
        u, j_end, j_start, length = _dtw_kernel(a, b, w, mcode, sym2, lo, hi, bool(open_begin),
                                                bool(open_end), np.inf, False, _DUMMY_I8, _DUMMY_I64,
                                                True, _NO_TAIL)
    if not np.isfinite(u):
        raise InputError("no finite-cost DTW alignment (samples share no finite channel)")
    path = None
    if return_path:
        path = _backtrack(dirs, offs, lo, p_n, int(j_end))
        length = path.shape[0]
        j_start = int(path[0, 1])
    span = (int(j_end) - int(j_start) + 1) if (open_begin or open_end) else q_n
    denom = p_n + span
    normalized = u / denom if sym2 else u / length
    return DTWResult(
        u=float(u), ubar=float(2.0 * u / denom), normalized=float(normalized),
        path_length=int(length), path=path, n_a=p_n, n_b=q_n, b_start=int(j_start),
        b_end=int(j_end), step=step, metric=metric, window=None if window is None else int(window),
    )
