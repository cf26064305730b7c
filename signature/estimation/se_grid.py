"""The evaluation grid of the polyfit standard errors: where they are computed, and the
interpolation in between.

The standard errors change along the curve only on the scale of a fit window (2m+1 samples):
they are functions of the windowed derivative estimates and of the local bias averages over
± m/2 samples. So, for uniform times, the delta method and the bias terms are evaluated at the
first and last R samples (R the largest window half-width: the edge fits, which change from
sample to sample), at every :func:`grid_step`-th sample in between, and at every sample of an
interval where a variance changes fast or is not finite (stops, κ → 0 for τ; :func:`fast_change`);
the standard errors are interpolated linearly in between. Non-uniform times: every sample
(step 1). bench/results/describe_speed.md measures the cost, docs/estimation.md the change of
the values against evaluating every sample.
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.signature.estimation import se_kernel_rule
from trajsig.signature.lazy_jit import lazy_jit

SE_STEP_DIVISOR = 6
"""The grid step is ⌈m/this⌉ samples (m the smallest half-width of the fits concerned)."""
SE_REFINE_RATIO = 1.25
"""Between two neighbouring grid samples whose variances of some channel differ by more than
this factor (or are not both finite), every sample is evaluated."""


def grid_step(m: int) -> int:
    """The grid step (samples) for fits of half-width ≥ ``m``: max(1, ⌈m/:data:`SE_STEP_DIVISOR`⌉)."""
    return max(1, -(-int(m) // SE_STEP_DIVISOR))


def grid_end(n: int, big: int, close: bool = False) -> int:
    """The first sample after the regular grid of :func:`grid_samples`: n − big (with ``close``:
    n − big − 1, the last sample before the last ``big``)."""
    return n - big - 1 if close else n - big


def grid_samples(n: int, big: int, step: int, close: bool = False) -> np.ndarray:
    """(b,) sorted sample indices: the first ``big``, every ``step``-th from ``big`` on below
    n − big (with ``close``: below n − big − 1, and then n − big − 1, the last sample before
    the last ``big``), the last ``big``; all n samples when step is 1 or n ≤ 2·big + 1."""
    if step <= 1 or n <= 2 * big + 1:
        return np.arange(n)
    end = grid_end(n, big, close)
    return np.concatenate([np.arange(big), np.arange(big, end, step), np.arange(end, n)])


def take_grid(a: np.ndarray, big: int, step: int, close: bool = False) -> np.ndarray:
    """The rows of ``a`` (N, ...) at :func:`grid_samples` (N, big, step, close): the regular part
    by a strided slice (a fancy-index gather is several times slower on large arrays)."""
    n = a.shape[0]
    if step <= 1 or n <= 2 * big + 1:
        return a
    end = grid_end(n, big, close)
    return np.concatenate([a[:big], a[big:end:step], a[end:]])


_CHUNK = 8192
"""Grid intervals per chunk of :func:`interpolate_grid` (its buffers, step × chunk, stay in the
L2 cache between the product, the sum, the transposed copy and the square root)."""


def interpolate_grid(vals: np.ndarray, n: int, big: int, step: int, close: bool = False,
                     root: bool = False) -> np.ndarray:
    """``np.interp(np.arange(n), at, v)`` (the same operations, so the same bits) for every row
    v of ``vals`` (K, b) or for ``vals`` (b,), at the samples ``at`` = :func:`grid_samples`
    (n, big, step, close) with step > 1 and n > 2·big + 1: the compiled loop where
    :mod:`~signature.estimation.se_kernel_rule` says so; else up to :data:`NP_INTERP_MAX` samples
    ``np.interp`` itself row by row, and above it one broadcast product per interval length
    instead of a search per sample, by chunks of :data:`_CHUNK` intervals. With ``root``
    the square root of those values (each chunk while it is in cache; the same bits as
    ``np.sqrt`` afterwards). Returns (K, n) (C-contiguous rows) or (n,)."""
    v = np.atleast_2d(vals)
    out = np.empty((v.shape[0], n))
    end = grid_end(n, big, close)
    k = -(-(end - big) // step)  # regular grid samples big, big + step, ... < end
    last = big + (k - 1) * step  # the last regular grid sample; then up to ``end``
    if ENABLED and se_kernel_rule.use_compiled(_interpolate_rows, n, COMPILED_MIN, UNLOADED_MIN,
                                                  SAVED_PER_SAMPLE):
        _interpolate_rows.compiled()(np.ascontiguousarray(v, dtype=np.float64), big, step, end, k, bool(root),
                                     out)
        return out if vals.ndim == 2 else out[0]
    if n <= NP_INTERP_MAX:
        at, x = grid_samples(n, big, step, close), np.arange(n, dtype=np.float64)
        for row, o in zip(v, out, strict=True):
            o[:] = np.interp(x, at, row)
        if root:
            np.sqrt(out, out=out)
        return out if vals.ndim == 2 else out[0]
    ramp = np.arange(step, dtype=np.float64)
    ramp_end = np.arange(end - last, dtype=np.float64)
    frac = np.empty((step, min(k - 1, _CHUNK)))  # one buffer for every row and chunk
    for row, o in zip(v, out, strict=True):  # per row: a 3-D broadcast has length-step inner loops
        grid = row[big:big + k]
        o[:big], o[end:] = row[:big], row[big + k:]
        if row[big + k] == grid[0] and np.all(grid == grid[0]):  # constant (speed): slope 0
            o[big:end] = np.sqrt(grid[0]) if root else grid[0]
            done = [o[:big], o[end:]]  # the rows' square roots still to take
        else:
            # intervals with a non-finite end: np.interp's own rule there (below)
            bad = np.flatnonzero(~(np.isfinite(grid[:-1]) & np.isfinite(grid[1:])))
            with np.errstate(invalid="ignore", over="ignore"):
                for c0 in range(0, k - 1, _CHUNK):
                    c1 = min(k - 1, c0 + _CHUNK)
                    f = frac[:, :c1 - c0]
                    np.multiply.outer(ramp, (grid[c0 + 1:c1 + 1] - grid[c0:c1]) / float(step), out=f)
                    f += grid[c0:c1]  # (step, chunk): long inner loops
                    seg = o[big + c0 * step:big + c1 * step]
                    seg.reshape(c1 - c0, step)[...] = f.T
                    for c in bad[(bad >= c0) & (bad < c1)]:
                        _exact_interval(o, big + c * step, step, grid[c], grid[c + 1])
                    if root:
                        np.sqrt(seg, out=seg)
                tail = o[last:end]
                np.multiply((row[big + k] - grid[-1]) / float(end - last), ramp_end, out=tail)
                tail += grid[-1]
                if not (np.isfinite(grid[-1]) and np.isfinite(row[big + k])):
                    _exact_interval(o, last, end - last, grid[-1], row[big + k])
            done = [o[:big], o[last:]]
        if root:
            for part in done:
                np.sqrt(part, out=part)
    return out if vals.ndim == 2 else out[0]


NP_INTERP_MAX = 12_000
"""Up to this many samples :func:`interpolate_grid`'s numpy path is np.interp itself, row by row:
below ~15 000 samples its search costs less than the chunk loop's ~20 numpy calls a row (six
rows: 89 against 264 µs CPU at 1500 samples, 270 / 446 at 5000, 538 / 645 at 10⁴, 855 / 870 at
1.5·10⁴; session 13, one process, load 16)."""


def _exact_interval(o: np.ndarray, base: int, length: int, left: float, right: float) -> None:
    """o[base:base + length] = np.interp of the samples base.. between the grid samples base
    (value ``left``) and base + length (``right``), one of them not finite: np.interp's rule
    (the left value at the grid sample itself, not 0·inf; where ramp·slope + left is NaN, the
    same from the right; NaN there too and equal ends: the left value), which the broadcast
    ramp·slope + left does not follow there (a finite neighbour of an inf became NaN)."""
    o[base:base + length] = np.interp(np.arange(base, base + length), [base, base + length], [left, right])


COMPILED_MIN = 200_000
"""Samples from which :func:`interpolate_grid` runs its compiled loop (:func:`_interpolate_rows`)
when numba's cache holds it (5× that without, :mod:`.se_kernel_rule`, which also follows
``TRAJSIG_SHORT_KERNEL``), and every call once that is compiled in the process: the same
operations, so the same bits, in one pass over the output instead of four (docs/performance.md
"τ smoothing")."""
UNLOADED_MIN = 64_000_000
"""Samples from which :func:`interpolate_grid` runs its compiled loop while nothing in the process
has imported numba (:mod:`.se_kernel_rule`): one call's saving pays for numba's import and the
kernel's cached load (~0.4 s CPU) only there: numpy chunks 19.7 ms against the loop's 13.4 ms for
5 rows of 10⁶ samples (secost22, session 12, one process, load 16), ~6 ns a sample."""
SAVED_PER_SAMPLE = 9e-9
"""CPU s per output sample that :func:`_interpolate_rows` saves against the numpy chunks below
:data:`COMPILED_MIN` (the rental of :mod:`.se_kernel_rule`), five rows: 9–14 ns measured at
2·10⁴ and 10⁵ samples (0.48 → 0.19 ms, 1.84 → 0.94 ms; session 13, one process, load 8)."""
ENABLED = True
"""False keeps every call on the numpy chunks (for measuring the two against each other)."""


@lazy_jit(cache=True, error_model="numpy")
def _interpolate_rows(v, big, step, end, k, root, out):  # pragma: no cover - compiled
    """:func:`interpolate_grid`'s values of every row of ``v`` (K, b) into ``out`` (K, n): the
    first ``big`` and the samples from ``end`` on copied, the constant row's value, or per
    interval ramp·slope + left value (slope = difference / step, as np.interp), the tail from
    the last regular grid sample to ``end`` likewise; with ``root`` their square roots."""
    n = out.shape[1]
    last = big + (k - 1) * step
    for q in range(v.shape[0]):
        row = v[q]
        o = out[q]
        for i in range(big):
            o[i] = math.sqrt(row[i]) if root else row[i]
        for i in range(end, n):
            x = row[big + k + i - end]
            o[i] = math.sqrt(x) if root else x
        g0 = row[big]
        same = row[big + k] == g0
        c = 0
        while same and c < k:
            same = row[big + c] == g0
            c += 1
        if same:  # constant (speed): slope 0
            x = math.sqrt(g0) if root else g0
            for i in range(big, end):
                o[i] = x
            continue
        fs = float(step)
        for c in range(k - 1):
            gc = row[big + c]
            g1 = row[big + c + 1]
            slope = (g1 - gc) / fs
            base = big + c * step
            for r in range(step):
                x = _interp_at(float(r), fs, slope, gc, g1)
                o[base + r] = math.sqrt(x) if root else x
        gl = row[big + k - 1]
        g1 = row[big + k]
        span = float(end - last)
        slope = (g1 - gl) / span
        for r in range(end - last):
            x = _interp_at(float(r), span, slope, gl, g1)
            o[last + r] = math.sqrt(x) if root else x


@lazy_jit(error_model="numpy")
def _interp_at(r, length, slope, left, right):  # pragma: no cover - compiled
    """np.interp's value r samples after a grid sample (``left``), ``length`` before the next
    (``right``), slope = (right − left)/length: the left value at r = 0, else r·slope + left;
    where that is NaN (an inf end) r − length from the right, and the left value if that is NaN
    too and the ends are equal."""
    if r == 0.0:
        return left
    x = r * slope + left
    if math.isnan(x):
        x = slope * (r - length) + right
        if math.isnan(x) and left == right:
            x = left
    return x


def fast_change(at: np.ndarray, var: np.ndarray) -> np.ndarray:
    """The samples strictly between neighbours of ``at`` ((b,), sorted) whose variances ``var``
    (K, b) of some channel differ by more than :data:`SE_REFINE_RATIO` or are not both finite."""
    lo, hi = var[:, :-1], var[:, 1:]
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi <= SE_REFINE_RATIO * lo)
                & (lo <= SE_REFINE_RATIO * hi))
    first = np.flatnonzero(bad.any(axis=0) & (np.diff(at) > 1))
    if first.size == 0:
        return first
    return np.concatenate([np.arange(at[i] + 1, at[i + 1]) for i in first])
