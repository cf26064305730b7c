"""The per-sample weighted local quadratic fits of :mod:`signature.estimation.tau_smoothing`.

For each sample i of a block: the five moments S_k = Σ_x K_k(x) w_{i+x} (k = 0..4) and the three
value sums V_k = Σ_x K_k(x) (w v)_{i+x} (k = 0..2) over x = −h..h, with K_k(x) = K(x) x^k the
kernel's power rows; from them the first row (c0, c1, c2) of the inverse moment matrix and the
smoothed value c0 V0 + c1 V1 + c2 V2 (:func:`first_row_of`); at the requested samples also the
noise variance fᵀ R f of the smoothed value, f_x = (w n)_{i+x} K(x) (c0 + c1 x + c2 x²) and R the
noise correlation of τ at lags x − y. Two implementations of one contract (:func:`window_fits`):
numpy (window matrices times the (2h+1, 5) power rows: fastest for short inputs) and a scalar
loop compiled by numba (:mod:`signature.lazy_jit`: one pass without (block, 2h+1) windows, from
:data:`MIN_WORK` samples × (2h+1) on, by the call's size only). They agree to rounding
(tests/signature/test_tau_smoothing.py).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import as_strided, sliding_window_view
from trajsig.signature.estimation.work_arrays import work_array
from trajsig.signature.lazy_jit import lazy_jit

DET_RTOL = 1e-9
"""A sample's quadratic (linear) fit is used when its moment determinant exceeds this × the
product of the diagonal moments; otherwise the next lower degree."""

MIN_WORK = 2_000_000
"""Samples × window length (2h+1) of a describe() call from which the compiled kernel runs:
~60 ms of the numpy path at 10⁵ samples (h = 14, docs/performance.md "τ smoothing"), against numba's
import and cached load of ~0.5–1 s of CPU once per process."""

ENABLED = True
"""False keeps every call on the numpy path (for measuring the two against each other)."""


def first_row_of(s0: np.ndarray, s1: np.ndarray, s2: np.ndarray, s3: np.ndarray,
                 s4: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row 0 (c0, c1, c2) of the inverse of [[S0, S1, S2], [S1, S2, S3], [S2, S3, S4]] (each (L,)):
    the coefficients of the regression weights a(x) = w K (c0 + c1 x + c2 x²); the linear, then
    the constant fit where the quadratic (linear) one is degenerate (:data:`DET_RTOL`); inf/NaN
    where S0 = 0 (no weight). :func:`_first_row_scalar` is the same for one sample."""
    with np.errstate(divide="ignore", invalid="ignore"):
        m00, m01, m02 = s2 * s4 - s3 * s3, s2 * s3 - s1 * s4, s1 * s3 - s2 * s2
        det = s0 * m00 + s1 * m01 + s2 * m02
        quad = det > DET_RTOL * s0 * s2 * s4
        c0, c1, c2 = m00 / det, m01 / det, m02 / det
        if not quad.all():  # the lower degrees where the quadratic fit is degenerate (rare)
            low = ~quad
            t0, t1, t2 = s0[low], s1[low], s2[low]
            det1 = t0 * t2 - t1 * t1
            lin = det1 > DET_RTOL * t0 * t2
            c0[low] = np.where(lin, t2 / det1, 1.0 / t0)
            c1[low] = np.where(lin, -t1 / det1, 0.0)
            c2[low] = 0.0
    return c0, c1, c2


@lazy_jit(error_model="numpy")
def _first_row_scalar(s0, s1, s2, s3, s4):  # pragma: no cover - compiled
    """:func:`first_row_of` for one sample: the same operations."""
    m00, m01, m02 = s2 * s4 - s3 * s3, s2 * s3 - s1 * s4, s1 * s3 - s2 * s2
    det = s0 * m00 + s1 * m01 + s2 * m02
    if det > DET_RTOL * s0 * s2 * s4:
        return m00 / det, m01 / det, m02 / det
    det1 = s0 * s2 - s1 * s1
    if det1 > DET_RTOL * s0 * s2:
        return s2 / det1, -s1 / det1, 0.0
    return 1.0 / s0, 0.0, 0.0


def scratch(rows: int, span: int) -> tuple[np.ndarray, ...]:
    """This thread's work arrays of :func:`window_fits` for blocks of up to ``rows`` samples and
    windows of ``span``: sums (rows, 5), value sums (rows, 3), f and f R (rows, span) each
    (float64, :func:`signature.estimation.work_arrays.work_array`; overwritten by every call,
    kept between calls).

    Fresh (block, 2h+1) temporaries come from the operating system on every describe() call
    (above malloc's mmap threshold): 180–270 minor page faults a call at 2000 samples, about half
    of the numpy path's time there (docs/performance.md "τ smoothing", session 10;
    bench/results/tau_smoothing_ab.md)."""
    return (work_array("tau_smoothing.sums", (rows, 5)), work_array("tau_smoothing.value_sums", (rows, 3)),
            work_array("tau_smoothing.f", (rows, span)), work_array("tau_smoothing.f_corr", (rows, span)))


TOEPLITZ_OUT = 8
"""Outputs per row of the blocked Toeplitz product of :func:`window_sums` (8: the fastest of 8,
16, 32 at 2000 and 8192 samples, h = 14)."""


TOEPLITZ_MIN = 1024
"""Outputs from which :func:`window_sums` runs the blocked product (below, the window product:
describe() at 200 and 2000 samples showed no gain, at 2·10⁴ 1.7 ms less CPU; se21, session 11)."""


@lru_cache(maxsize=64)
def _taps(k_bytes: bytes, f: int, span: int) -> np.ndarray:
    """(TOEPLITZ_OUT − 1 + span, TOEPLITZ_OUT·f) taps of :func:`window_sums` for the kernel rows
    (f, span) given by their bytes: column r·f + j holds row j shifted down by r. Cached;
    read-only."""
    k = np.frombuffer(k_bytes, dtype=np.float64).reshape(f, span)
    b = TOEPLITZ_OUT
    taps = np.zeros((b - 1 + span, b, f))
    for r in range(b):
        taps[r:r + span, r, :] = k.T
    taps = taps.reshape(b - 1 + span, b * f)
    taps.setflags(write=False)
    return taps


def window_sums(src: np.ndarray, k: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out (L, F) = Σ_x k[f, x]·src[i + x] (the windows of ``src`` (≥ L + span − 1,) times the
    kernel rows ``k`` (F, span)), as one dense matrix product: rows of ``src`` starting every
    :data:`TOEPLITZ_OUT` samples (a strided view, no copy) times the taps shifted by 0, 1, ...,
    :data:`TOEPLITZ_OUT` − 1 (BLAS; the sliding-window product ``sliding_window_view(src, span)
    @ k.T`` runs numpy's unblocked loop over its overlapping rows: 0.36 → 0.15 ms CPU at 8192
    samples, 0.11 → 0.05 at 2000, h = 14, se21 session 11, one thread; the same sums to
    rounding, ~2e-16 of the largest). The last L mod :data:`TOEPLITZ_OUT` outputs by the
    window product. Returns ``out``."""
    f, span = k.shape
    n = out.shape[0]
    if src.ndim != 1 or src.shape[0] < n + span - 1:
        raise ValueError(f"window_sums needs a 1-D input of at least {n + span - 1} samples for {n} "
                         f"outputs of a {span}-tap window, got shape {src.shape}")
    b = TOEPLITZ_OUT
    rows = n // b if n >= TOEPLITZ_MIN else 0
    if rows:
        width = b - 1 + span
        windows = as_strided(src, (rows, width), (b * src.strides[0], src.strides[0]), writeable=False)
        np.matmul(windows, _taps(k.tobytes(), f, span), out=out[:rows * b].reshape(rows, b * f))
    if rows * b < n:
        np.matmul(sliding_window_view(src[rows * b:n + span - 1], span), k.T, out=out[rows * b:])
    return out


def window_fits(w: np.ndarray, wv: np.ndarray, wn: np.ndarray, kx: np.ndarray, corr: np.ndarray,
                at: np.ndarray | None, fits: np.ndarray, noise_var: np.ndarray) -> None:
    """The fits and the noise variance of a block of L samples by numpy's window matrices
    (module docstring; :func:`smooth_compiled` the same in its loops).

    Parameters
    ----------
    w, wv, wn : (L + 2h,) C-contiguous weights, weights × values, weights × noise se of samples
        i − h .. i + h for each of the L samples (0 outside the data).
    kx : (5, 2h+1) the kernel's power rows K(x) x^k, x = −h..h.
    corr : (2h+1, 2h+1) noise correlation R[x, y] = ρ(|x − y|).
    at : (G,) int64 block samples whose noise variance is wanted; None: every sample.
    fits : (4, L) written: c0, c1, c2 and the smoothed value.
    noise_var : (G,) (or (L,)) written.
    """
    span = kx.shape[1]
    n = fits.shape[1]
    g = n if at is None else at.size
    s_buf, v_buf, f_buf, fr_buf = scratch(max(n, g), span)
    s = window_sums(w, kx, s_buf[:n])  # (L, 5)
    v = window_sums(wv, kx[:3], v_buf[:n])  # (L, 3)
    c0, c1, c2 = first_row_of(*s.T)
    fits[0], fits[1], fits[2] = c0, c1, c2
    with np.errstate(invalid="ignore"):
        fits[3] = c0 * v[:, 0] + c1 * v[:, 1] + c2 * v[:, 2]
        wins = sliding_window_view(wn, span)
        if at is not None:
            wins, c0, c1, c2 = wins[at], c0[at], c1[at], c2[at]  # (np.take with out=: 3× slower)
        # f = wins K(x) (c0 + c1 x + c2 x²) = wins · ([c0 c1 c2] @ kx[:3]) in the buffers: one
        # BLAS product and one multiplication instead of five passes over (L, 2h+1) (the same
        # values to rounding; fresh (L, 2h+1) temporaries cost 180–270 page faults a call at 2000
        # samples, docs/performance.md "τ smoothing", session 10)
        f = np.matmul(np.column_stack((c0, c1, c2)), kx[:3], out=f_buf[:g])
        f *= wins
        noise_var[:] = np.einsum("bx,bx->b", np.matmul(f, corr, out=fr_buf[:g]), f)


@lazy_jit(error_model="numpy")
def _usable_at(values, se, edge, u):  # pragma: no cover - compiled
    """Whether sample u carries weight (tau_smoothing_inputs.usable)."""
    v, sv = values[u], se[u]
    return math.isfinite(v) and sv > 0.0 and sv < math.inf and edge <= u < values.shape[0] - edge


@lazy_jit(cache=True, error_model="numpy")
def min_usable_se(values, se, edge):  # pragma: no cover - compiled
    """The smallest se of the usable samples (inf if none): tau_smoothing._smooth's se_min.
    (:func:`_usable_at` without branches: v − v == 0 is "v finite", s < out (≤ inf) implies
    s < inf, a NaN compares false; 15 → 1.1 ms at 10⁶ samples, docs/performance.md "τ smoothing".)"""
    out = math.inf
    for u in range(edge, values.shape[0] - edge):
        s = se[u]
        v = values[u]
        out = s if (v - v == 0.0) and s > 0.0 and s < out else out
    return out


@lazy_jit(error_model="numpy")
def _inputs(values, se, bias, extra2, edge, se_min, lo, s, e, w, wv, wn, own):  # pragma: no cover
    """w, wv, wn[j] of sample lo + j (0 outside the data or where not usable), and own[:, u − s]
    = (usable, bias b, noise se, value, se, smoothing bias² B²) of the samples u = s..e−1
    (tau_smoothing_inputs.block_inputs)."""
    n = values.shape[0]
    for j in range(w.size):
        u = lo + j
        ww = wwv = wwn = 0.0
        use = False
        if 0 <= u < n:
            v, sv = values[u], se[u]
            use = _usable_at(values, se, edge, u)
            bb = bias[u]
            if not (bb >= 0.0 and use):  # a NaN bias counts as 0
                bb = 0.0
            elif bb > sv:
                bb = sv
            noise = 0.0
            if use:
                noise = math.sqrt(max(sv * sv - bb * bb, 0.0))
                ww = (se_min / sv) ** 2
                wwv = ww * v
                wwn = ww * noise
            if s <= u < e:
                k = u - s
                own[0, k] = 1.0 if use else 0.0
                own[1, k], own[2, k], own[3, k], own[4, k] = bb, noise, v, sv
                own[5, k] = extra2[u]
        w[j], wv[j], wn[j] = ww, wwv, wwn


@lazy_jit(error_model="numpy")
def _fits(w, wv, kx, n, acc, fits):  # pragma: no cover - compiled
    """fits[:, :n] = c0, c1, c2 and the smoothed value of the first n samples (:func:`window_fits`),
    the sums with the samples innermost (independent: SIMD) in ``acc`` (8, ≥ n), four taps per
    pass over the samples (the additions in the order of one tap per pass, so the same bits, with
    a third of the loads and stores: 41 → 26 µs per 1024-sample block at h = 14, docs/performance.md
    "τ smoothing", session 10)."""
    span = kx.shape[1]
    for k in range(8):
        src = w if k < 5 else wv
        row = acc[k]
        kk = k if k < 5 else k - 5
        for i in range(n):
            row[i] = 0.0
        x = 0
        while x + 4 <= span:
            c0, c1, c2, c3 = kx[kk, x], kx[kk, x + 1], kx[kk, x + 2], kx[kk, x + 3]
            for i in range(n):
                row[i] = (row[i] + c0 * src[i + x] + c1 * src[i + x + 1] + c2 * src[i + x + 2]
                          + c3 * src[i + x + 3])
            x += 4
        while x < span:
            c = kx[kk, x]
            for i in range(n):
                row[i] += c * src[i + x]
            x += 1
    for i in range(n):
        c0, c1, c2 = _first_row_scalar(acc[0, i], acc[1, i], acc[2, i], acc[3, i], acc[4, i])
        fits[0, i] = c0
        fits[1, i] = c1
        fits[2, i] = c2
        fits[3, i] = c0 * acc[5, i] + c1 * acc[6, i] + c2 * acc[7, i]


@lazy_jit(error_model="numpy")
def _noise_var(wn, kx, corr, fits, at, g, f, out):  # pragma: no cover - compiled
    """out[:g] = fᵀ R f at the block samples at[:g] (:func:`window_fits`); f (2h+1, ≥ g) scratch."""
    span = kx.shape[1]
    h = (span - 1) // 2
    for x in range(span):
        u = float(x - h)
        k0 = kx[0, x]
        for j in range(g):
            i = at[j]
            f[x, j] = wn[i + x] * k0 * (fits[0, i] + u * (fits[1, i] + u * fits[2, i]))
    for j in range(g):
        out[j] = 0.0
    for x in range(span):  # by the symmetry of R
        for y in range(x, span):
            r = corr[x, y] if y == x else 2.0 * corr[x, y]
            for j in range(g):
                out[j] += r * f[x, j] * f[y, j]


@lazy_jit(error_model="numpy")
def _decide(fits, nv, at, g, own, k, ok, res):  # pragma: no cover - compiled
    """ok[:k] and res[:, :k] = (smoothed, its se) of the block's k samples from the noise variance
    nv at at[:g] (np.interp's rule where g < k: exact at a grid sample, linear in between, inf
    next to a non-finite one) and the own arrays (tau_smoothing._smooth's rule)."""
    j = 0
    for i in range(k):
        if g == k:
            q = nv[i]
        else:
            while j + 1 < g and at[j + 1] <= i:
                j += 1
            a, b = nv[j], nv[min(j + 1, g - 1)]
            a = math.inf if math.isnan(a) else a
            b = math.inf if math.isnan(b) else b
            q = a if at[j] == i else (b - a) / (at[j + 1] - at[j]) * (i - at[j]) + a
        sm = fits[3, i]
        sse = math.nan if math.isnan(q) else math.sqrt(max(q, 0.0) + own[1, i] ** 2 + own[5, i])
        ok[i] = (own[0, i] > 0.0 and math.isfinite(sm) and sse < own[4, i]
                 and abs(sm - own[3, i]) <= 2.0 * own[2, i])
        res[0, i], res[1, i] = sm, sse


@lazy_jit(cache=True, error_model="numpy")
def smooth_compiled(values, se, bias, extra2, h, kx, corr, edge, se_min, step, block,  # pragma: no cover
                    out, out_se):
    """tau_smoothing._smooth as one compiled call (the same blocks, rules and results; ``out``,
    ``out_se`` may be ``values``, ``se``: a block's results are written after the next block
    has read its inputs)."""
    n = values.shape[0]
    span = 2 * h + 1
    w, wv, wn = np.empty(block + 1 + 2 * h), np.empty(block + 1 + 2 * h), np.empty(block + 1 + 2 * h)
    own = np.empty((6, block))
    acc, fits = np.empty((8, block + 1)), np.empty((4, block + 1))
    at = np.empty(block + 2, dtype=np.int64)
    f, nv = np.empty((span, block + 2)), np.empty(block + 2)
    ok, pend_ok = np.zeros(block, dtype=np.bool_), np.zeros(block, dtype=np.bool_)
    res, pend = np.empty((2, block)), np.empty((2, block))
    pend_s, pend_k = 0, 0
    for s in range(0, n, block):
        e = min(s + block, n)
        e_fit = min(e + 1, n) if step > 1 else e
        m = e_fit - s
        k = e - s
        r = m + 2 * h
        _inputs(values, se, bias, extra2, edge, se_min, s - h, s, e, w[:r], wv[:r], wn[:r], own)
        for i in range(pend_k):
            if pend_ok[i]:
                out[pend_s + i] = pend[0, i]
                out_se[pend_s + i] = pend[1, i]
        _fits(w, wv, kx, m, acc, fits)
        g = 0
        for i in range(0, m, step):
            at[g] = i
            g += 1
        if e == n and at[g - 1] != n - 1 - s:
            at[g] = n - 1 - s
            g += 1
        _noise_var(wn, kx, corr, fits, at, g, f, nv)
        _decide(fits, nv, at, g, own, k, ok, res)
        ok, pend_ok = pend_ok, ok
        res, pend = pend, res
        pend_s, pend_k = s, k
    for i in range(pend_k):
        if pend_ok[i]:
            out[pend_s + i] = pend[0, i]
            out_se[pend_s + i] = pend[1, i]


def use_kernel(samples: int, span: int) -> bool:
    """Whether tau_smoothing runs :func:`smooth_compiled` for ``samples`` × ``span`` work: from
    :data:`MIN_WORK` on, by the call's size only (never by what ran before in the process, by
    numba's cache or by ``TRAJSIG_SHORT_KERNEL``, so a call gives the same bits in any process
    and under either short-kernel mode: the kernel agrees with the numpy path only to rounding)."""
    return ENABLED and samples * span >= MIN_WORK
