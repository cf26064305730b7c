"""Dynamic time warping between multichannel sequences (Wu & Li 2010, Section 5, Eq. 15).

The local cost between sample i of ``a`` (P, C) and sample j of ``b`` (Q, C) is

    d(i, j) = ( Σ_c w_c |a_ic − b_jc|^p · W / W_ij )^(1/p)

over the channels c where *both* values are finite, with W = Σ_c w_c and W_ij the sum of the
weights of the channels used (NaN channels are dropped and the weights renormalised;
docs/matching.md). ``metric="l2"`` is p = 2, ``"l1"`` is p = 1, ``"sqeuclidean"`` is the squared
L2 cost (no root; the cost that dtaidistance accumulates). A pair of samples with no channel finite in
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

Two implementations of the same recursion give the same bits: a NumPy anti-diagonal wavefront
(:mod:`~trajsig.signature.matching.dtw_wavefront`, nothing to compile) and numba kernels
(:mod:`~trajsig.signature.matching.dtw_kernels`, ``cache=True``);
:mod:`~trajsig.signature.matching.dtw_engine` picks one per call. Ties prefer the diagonal, then
the vertical (i−1) step, then the horizontal one.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.matching import dtw_engine, dtw_wavefront
from trajsig.signature.matching.dtw_kernels import backtrack, dtw_kernel

STEPS = ("symmetric1", "symmetric2")
METRICS = ("l2", "l1", "sqeuclidean")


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
    if math.isfinite(arr.sum()):  # the common case: one reduction (NaN or ±inf make it non-finite)
        return np.ascontiguousarray(arr)
    if np.isinf(arr).any():
        raise InputError(f"{name}: contains infinite values")
    empty = np.isnan(arr).all(axis=1)
    if empty.any():
        raise InputError(f"{name}: sample {int(np.flatnonzero(empty)[0])} has no finite channel")
    return np.ascontiguousarray(arr)


def band(p_n: int, q_n: int, window: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Per-row column limits (lo, hi), each (P,) int64, of the Sakoe–Chiba band.

    Half-width ``window`` (samples of the second sequence) around j = i (Q−1)/(P−1); ``None``
    is the full matrix. A row narrower than one sample keeps its nearest cell, and rows are
    widened where needed so that consecutive rows connect.
    """
    lo, hi, _, _ = _band_layout(p_n, q_n, _checked_window(window))
    return lo.copy(), hi.copy()


def _checked_window(window: int | None) -> int | None:
    """``window`` as an int (None: no band), or InputError."""
    if window is not None and (int(window) != window or window < 0):
        raise InputError(f"window must be a non-negative integer number of samples, got {window!r}")
    return None if window is None else int(window)


@functools.lru_cache(maxsize=256)
def _band_layout(p_n: int, q_n: int, window: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(lo, hi, offs, cells) of the band, kept per (P, Q, window) (internal: never modified):
    row limits, each row's offset in a one-byte-per-cell array of step codes, and the cell count."""
    lo, hi = dtw_wavefront.band_limits(p_n, q_n, -1.0 if window is None else float(window))
    widths = hi - lo + 1
    offs = np.zeros(p_n, np.int64)
    np.cumsum(widths[:-1], out=offs[1:])
    return lo, hi, offs, int(widths.sum())


def step_metric_codes(step: str, metric: str) -> tuple[bool, int]:
    """(symmetric2?, metric code) of validated ``step`` and ``metric`` names (kernel arguments).

    Raises
    ------
    InputError
        An unknown step pattern or metric.
    """
    if step not in STEPS:
        raise InputError(f"step must be one of {', '.join(STEPS)}, got {step!r}")
    if metric not in METRICS:
        raise InputError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
    return step == "symmetric2", METRICS.index(metric)


def channel_weights(weights: np.ndarray | None, c_n: int) -> np.ndarray:
    """(C,) validated float64 channel weights (``None``: all 1).

    Raises
    ------
    InputError
        Wrong count, negative, non-finite or all-zero weights.
    """
    if weights is None:
        return _unit_weights(c_n)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape[0] != c_n:
        raise InputError(f"weights: expected {c_n} values, got {w.shape[0]}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise InputError("weights must be finite, non-negative and not all zero")
    return np.ascontiguousarray(w)


@functools.lru_cache(maxsize=16)
def _unit_weights(c_n: int) -> np.ndarray:
    """(C,) ones, kept per C (internal: never modified)."""
    return np.ones(c_n)


def _prepare(a, b, step, metric, window, open_begin, open_end, weights):
    a = as_sequence(a, "a")
    b = as_sequence(b, "b")
    if a.shape[1] != b.shape[1]:
        raise InputError(f"a has {a.shape[1]} channels but b has {b.shape[1]}")
    sym2, mcode = step_metric_codes(step, metric)
    if window is not None and (open_begin or open_end):
        raise InputError("a window cannot be combined with open_begin/open_end (subsequence mode)")
    layout = _band_layout(a.shape[0], b.shape[0], _checked_window(window))
    return a, b, sym2, mcode, layout, channel_weights(weights, a.shape[1])


_DUMMY_I8 = np.zeros(1, np.int8)
_DUMMY_I64 = np.zeros(1, np.int64)
_NO_TAIL = np.zeros(1)
_KERNELS = (dtw_kernel, backtrack)


def _recursion(a, b, w, mcode, sym2, layout, open_begin, open_end, cutoff, store, track):
    """(u, j_end, j_start, path_length, path or None) from the wavefront or the compiled kernel
    (:mod:`~trajsig.signature.matching.dtw_engine`); the path only when ``store``."""
    p_n, q_n = a.shape[0], b.shape[0]
    lo, hi, offs, cells = layout
    if dtw_engine.use_compiled(_KERNELS, dtw_engine.predicted_seconds(cells, p_n + q_n),
                               (p_n + q_n) * p_n):
        if not store:
            u, j_end, j_start, length = dtw_kernel(a, b, w, mcode, sym2, lo, hi, open_begin,
                                                   open_end, cutoff, False, _DUMMY_I8, _DUMMY_I64,
                                                   track, _NO_TAIL)
            return u, j_end, j_start, length, None
        dirs = np.empty(cells, np.int8)
        u, j_end, j_start, length = dtw_kernel(a, b, w, mcode, sym2, lo, hi, open_begin, open_end,
                                               cutoff, True, dirs, offs, track, _NO_TAIL)
        path = backtrack(dirs, offs, lo, p_n, j_end) if u < np.inf else None
        return u, j_end, j_start, length, path
    t0 = time.perf_counter()
    u, j_end, j_start, length, path = dtw_wavefront.recursion(
        a, b, w, mcode, sym2, lo, hi, open_begin, open_end, cutoff, store, track)
    dtw_engine.charge(time.perf_counter() - t0)
    return u, j_end, j_start, length, path


def dtw_distance(a: np.ndarray, b: np.ndarray, *, step: str = "symmetric2", window: int | None = None,
                 open_begin: bool = False, open_end: bool = False, metric: str = "l2",
                 weights: np.ndarray | None = None, cutoff: float = np.inf) -> float:
    """Accumulated DTW cost u only (the fast path: two rows of memory, no path).

    Args are as in :func:`dtw`; ``cutoff`` abandons early and returns ``inf`` as soon as u
    cannot stay below it (used by nearest-neighbour search). Also ``inf`` (no error) when no
    finite-cost alignment exists.
    """
    a, b, sym2, mcode, layout, w = _prepare(a, b, step, metric, window, open_begin, open_end, weights)
    track = bool(open_begin and open_end)
    u = _recursion(a, b, w, mcode, sym2, layout, bool(open_begin), bool(open_end), float(cutoff),
                   False, track)[0]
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
        return_path: also return the warping path. Memory: one byte per band cell (also
            without the path, which gives the path length), except with both ends open.
        metric: ``"l2"`` (default), ``"l1"`` or ``"sqeuclidean"``.
        weights: (C,) non-negative channel weights (default all 1).

    Raises:
        InputError: bad shapes, infinite values, a sample with no finite channel, bad options,
            or no finite-cost alignment.
    """
    a, b, sym2, mcode, layout, w = _prepare(a, b, step, metric, window, open_begin, open_end, weights)
    p_n, q_n = a.shape[0], b.shape[0]
    # The path (and from it the path length and start) comes from step codes stored by the
    # value kernel, one byte per band cell; only with both ends open does the kernel track the
    # start and length per cell instead, because the end is chosen by the matched span.
    track = bool(open_begin and open_end)
    store = return_path or not track
    u, j_end, j_start, length, path = _recursion(a, b, w, mcode, sym2, layout, bool(open_begin),
                                                 bool(open_end), np.inf, store, track)
    if not math.isfinite(u):
        raise InputError("no finite-cost DTW alignment (samples share no finite channel)")
    if store:
        length = path.shape[0]
        j_start = int(path[0, 1])
        if not return_path:
            path = None
    span = (int(j_end) - int(j_start) + 1) if (open_begin or open_end) else q_n
    denom = p_n + span
    normalized = u / denom if sym2 else u / length
    return DTWResult(
        u=float(u), ubar=float(2.0 * u / denom), normalized=float(normalized),
        path_length=int(length), path=path, n_a=p_n, n_b=q_n, b_start=int(j_start),
        b_end=int(j_end), step=step, metric=metric, window=None if window is None else int(window),
    )
