"""Discrete orthonormal polynomials on uniform windows: every local-fit degree at once.

On the 2m+1 uniformly spaced samples of a window (u = k/m, k = −m..m) let q_0..q_L be the
orthonormal polynomials (QR of the Legendre Vandermonde matrix). The least-squares fit of degree
p is Σ_{l≤p} a_l q_l with a_l = Σ_k q_l(u_k) x_k, so one projection of the data onto q_0..q_L
gives the fits of *all* degrees ≤ L, and the difference between the degree-p and degree-(p+2)
fits is just −(a_{p+1} q_{p+1} + a_{p+2} q_{p+2}). :func:`signature.estimation.noise.choose_windows`
uses this to measure the bias of ~200 candidate (m, p) fits with one projection per half-width
instead of two filters per candidate. Uniform spacing only; all tables are in units of the
window half-width (divide the j-th derivative by (m·Δt)^j).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as L
from trajsig.signature.lazy_jit import lazy_jit

MAX_DERIV = 4
MAX_DEGREE = 10
"""Highest polynomial degree of the bases (candidate degree 8 + the reference's 2)."""


@dataclass(frozen=True, eq=False)
class WindowBasis:
    """Orthonormal polynomial basis of one uniform window of half-width m.

    Attributes:
        q: (2m+1, L+1) the basis evaluated at the window's samples (columns orthonormal).
        rows: (2m+1, J+1, L+1) d^j q_l / du^j at each sample offset (row m: the centre).
        degree: L = min(MAX_DEGREE, 2m), the highest degree the window supports.
    """

    q: np.ndarray
    rows: np.ndarray
    degree: int

    @property
    def centre(self) -> np.ndarray:
        """(J+1, L+1) derivatives of the basis at the window centre (exact zeros where the
        parity of j and l differ)."""
        return self.rows[(self.rows.shape[0] - 1) // 2]


@lru_cache(maxsize=64)
def legendre_derivatives(degree: int, max_deriv: int) -> np.ndarray:
    """(max_deriv+1, degree+1, degree+1): column l of slice j holds the Legendre coefficients of
    d^j P_l / du^j. Cached; read-only."""
    # P_l' = Σ (2k + 1) P_k over k = l − 1, l − 3, ...: one integer matrix, the orders its powers
    # (exact: every entry is a small integer)
    k, ell = np.arange(degree + 1)[:, None], np.arange(degree + 1)[None, :]
    der = np.where((k < ell) & ((ell - k) % 2 == 1), 2.0 * k + 1.0, 0.0)
    out = np.empty((max_deriv + 1, degree + 1, degree + 1))
    out[0] = np.eye(degree + 1)
    for j in range(1, max_deriv + 1):
        out[j] = der @ out[j - 1]
    out.setflags(write=False)
    return out


@lru_cache(maxsize=256)
def window_basis(m: int, max_degree: int = MAX_DEGREE) -> WindowBasis:
    """The :class:`WindowBasis` of half-width ``m`` (degree min(max_degree, 2m)), cached."""
    deg = min(max_degree, 2 * m)
    u = np.arange(-m, m + 1, dtype=np.float64) / m
    vander = L.legvander(u, deg)  # (w, L+1)
    q, r = np.linalg.qr(vander)
    rinv = np.linalg.solve(r, np.eye(deg + 1))  # Legendre coefficients of each q_l (columns)
    der = legendre_derivatives(deg, MAX_DERIV)  # d^j P_i in Legendre coefficients
    rows = np.ascontiguousarray(((vander @ der) @ rinv).transpose(1, 0, 2))  # (w, J+1, L+1)
    parity = (np.arange(MAX_DERIV + 1)[:, None] + np.arange(deg + 1)[None, :]) % 2 == 1
    rows[m][parity] = 0.0  # the centre derivative of an odd/even q_l of the other parity
    for a in (q, rows):
        a.setflags(write=False)
    return WindowBasis(q, rows, deg)


def windows(x: np.ndarray, centres: np.ndarray, m: int, out: np.ndarray | None = None) -> np.ndarray:
    """(2m+1, c·d) samples of ``x`` (n, d) at offsets −m..m (rows) around each centre (columns,
    centre-major): the projection of any half-width ≤ m takes a contiguous block of rows.
    ``out``: a C-contiguous (2m+1, c, d) float64 array to write them into (else a new one)."""
    idx = centres[None, :] + np.arange(-m, m + 1)[:, None]  # (2m+1, c)
    if out is None:
        out = np.empty((2 * m + 1, centres.size, x.shape[1]))
    for d in range(x.shape[1]):  # 1-D gathers per column: ~2.5x faster than x[idx] at 200 samples
        out[:, :, d] = x[:, d][idx]
    return out.reshape(2 * m + 1, -1)


TIE_RTOL = 1e-9
"""A later candidate replaces the best so far in :func:`first_best` only when smaller by more than
this relative amount."""


def first_best(values: np.ndarray, compiled: bool = False) -> np.ndarray:
    """(J,) index per column of ``values`` (K, J), each ≥ 0 or NaN, of the first candidate that
    no later one beats by more than a relative :data:`TIE_RTOL` (a sequential scan: ties keep the earlier
    candidate); −1 where no value is finite. A candidate that wins beats every earlier value, so
    only the running minima of each column are scanned. With ``compiled`` (or once
    :func:`first_best_kernel` is compiled in the process) the same scan runs as one compiled loop
    (the same comparisons and products, so the same indices)."""
    vals = np.asarray(values, dtype=np.float64)
    out = np.full(vals.shape[1], -1, dtype=np.int64)
    if compiled or first_best_kernel.is_compiled:
        first_best_kernel.compiled()(np.ascontiguousarray(vals), 1 - TIE_RTOL, out)
        return out
    running = np.minimum.accumulate(np.where(np.isnan(vals), np.inf, vals), axis=0)
    at = (vals <= running).T  # (J, K): the running minima, scanned column by column
    cols, rows = np.nonzero(at)
    best = [np.inf] * vals.shape[1]
    for j, i, v in zip(cols.tolist(), rows.tolist(), vals.T[at].tolist(), strict=True):
        if v < best[j] * (1 - TIE_RTOL):
            best[j] = v
            out[j] = i
    return out


@lazy_jit(cache=True, error_model="numpy")
def first_best_kernel(vals, tie_factor, out):  # pragma: no cover - compiled
    """:func:`first_best` of ``vals`` (K, J) into ``out`` (J,) (−1 where nothing is chosen):
    per column the running minimum (NaN left out) and, at each value that reaches it, the
    replacement test ``v < best·tie_factor`` (``tie_factor`` = 1 − :data:`TIE_RTOL`)."""
    k_n, j_n = vals.shape
    for j in range(j_n):
        best = np.inf
        run = np.inf
        for i in range(k_n):
            v = vals[i, j]
            if v <= run:  # False for NaN, as numpy's v <= running minimum
                if v < best * tie_factor:
                    best = v
                    out[j] = i
                run = v


def near_tie(values: np.ndarray, margin: float = 1e-10) -> bool:
    """Whether two finite values of a column of ``values`` (K, J) have a ratio within a relative
    ``margin`` of :func:`first_best`'s threshold 1 − :data:`TIE_RTOL`: where values that agree only
    to rounding (~1e-12 relative, e.g. one table from numpy and one from a compiled kernel that sums
    in another order) could make :func:`first_best` choose differently. Each column is sorted once
    (columns as rows, the values left out as +inf at their ends) and searched in its finite part;
    once :func:`first_best_kernel` is compiled in the process, by :func:`near_tie_kernel` (the same
    comparisons of the same products, so the same answer)."""
    v = np.asarray(values, dtype=np.float64)
    if first_best_kernel.is_compiled:
        return bool(near_tie_kernel.compiled()(np.ascontiguousarray(v), 1.0 - TIE_RTOL, margin))
    return _near_tie_numpy(v, margin)


def _near_tie_numpy(v: np.ndarray, margin: float) -> bool:
    """:func:`near_tie` by numpy (``v`` (K, J) float64)."""
    srt = np.sort(np.where(np.isfinite(v) & (v > 0), v, np.inf).T, axis=1)  # (J, K)
    with np.errstate(invalid="ignore"):
        ratio = srt[:, :-1] / srt[:, 1:]  # neighbours in size: the closest distinct pairs
    if not np.any((ratio >= (1.0 - TIE_RTOL) * (1.0 - margin)) & (ratio < 1.0)):
        return False  # no two distinct values even that close: none at the threshold either
    at = srt * (1.0 - TIE_RTOL)  # where a smaller value would just tie with each
    hi, lo = at * (1 + margin), at * (1 - margin)
    for j, c in enumerate(np.count_nonzero(srt < np.inf, axis=1).tolist()):
        s = srt[j, :c]
        if np.any(np.searchsorted(s, hi[j, :c], "right") > np.searchsorted(s, lo[j, :c], "left")):
            return True
    return False


@lazy_jit(cache=True, error_model="numpy")
def near_tie_kernel(v, tie_factor, margin):  # pragma: no cover - compiled
    """:func:`near_tie` of ``v`` (K, J), ``tie_factor`` = 1 − :data:`TIE_RTOL`: the columns'
    finite positive values sorted (insertion: a few hundred values), the neighbour ratios tested
    first (over every column, as numpy's early exit), then each value's tie window searched in
    its column by bisection (numpy's searchsorted, left and right). Plain loops: numba compiles
    them in well under a second, where its np.sort and np.searchsorted took ~6 s of CPU."""
    k_n, j_n = v.shape
    srt = np.empty((j_n, k_n))
    cnt = np.zeros(j_n, dtype=np.int64)
    close = False
    low = tie_factor * (1.0 - margin)
    for j in range(j_n):
        s = srt[j]
        c = 0
        for i in range(k_n):
            x = v[i, j]
            if np.isfinite(x) and x > 0:
                k = c
                while k > 0 and s[k - 1] > x:
                    s[k] = s[k - 1]
                    k -= 1
                s[k] = x
                c += 1
        cnt[j] = c
        for i in range(c - 1):
            r = s[i] / s[i + 1]
            if r >= low and r < 1.0:
                close = True
    if not close:
        return False
    for j in range(j_n):
        s = srt[j]
        c = cnt[j]
        for i in range(c):
            at = s[i] * tie_factor
            hi = at * (1 + margin)
            lo = at * (1 - margin)
            a, b = 0, c  # first index with s >= lo
            while a < b:
                mid = (a + b) // 2
                if s[mid] < lo:
                    a = mid + 1
                else:
                    b = mid
            left = a
            a, b = 0, c  # first index with s > hi
            while a < b:
                mid = (a + b) // 2
                if s[mid] <= hi:
                    a = mid + 1
                else:
                    b = mid
            if a > left:
                return True
    return False


def near_tie_within(values: np.ndarray, rel: np.ndarray, margin: float = 1e-10) -> bool:
    """:func:`near_tie` with a rounding per value: whether two finite positive values a ≥ b of a
    column of ``values`` (K, J) (NaN: left out) have a ratio b/a within rel_a + rel_b + ``margin``
    (relative) of :func:`first_best`'s threshold 1 − :data:`TIE_RTOL`, where ``rel`` (K, J)
    bounds each value's relative rounding (e.g. of a compiled measurement against numpy's):
    where the two measurements could make :func:`first_best` choose differently. All columns at
    once: the values' logarithms, each column shifted into a range of its own, sorted once."""
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v) & (v > 0)
    if np.count_nonzero(ok) < 2:
        return False
    col = np.broadcast_to(np.arange(v.shape[1]), v.shape)[ok]
    key = np.log(v[ok]) + _COLUMN_SPAN * col  # |log| < 745 for every positive float64
    order = np.argsort(key, kind="stable")
    key = key[order]
    r = np.asarray(rel, dtype=np.float64)[ok][order]
    with np.errstate(divide="ignore"):
        r = np.where(r < 0.5, -np.log1p(-np.minimum(r, 0.5)), np.inf)  # as a width in log (≥ rel)
    target = key + np.log1p(-TIE_RTOL)  # where a smaller value would just tie with each
    wide = r + r.max() + margin  # every pair's window lies within this one
    lo = np.searchsorted(key, target - wide, "left")
    hi = np.searchsorted(key, target + wide, "right")
    idx = np.arange(key.size)
    for k in range(int((hi - lo).max(initial=0))):  # the few values in each window, one at a time
        b = lo + k
        inside = (b < hi) & (b != idx)
        if not np.any(inside):
            continue
        a, b = idx[inside], b[inside]
        if np.any(np.abs(key[b] - target[a]) <= r[a] + r[b] + margin):
            return True
    return False


_COLUMN_SPAN = 4096.0
"""Offset between the columns' log-value ranges in :func:`near_tie_within`."""
