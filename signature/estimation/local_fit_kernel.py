"""Local least-squares polynomial fits against non-uniform times, one compiled pass per sample.

For sample i with window centre c (2m+1 samples) the times are mapped to u = (t − t_c)/h on
[−1, 1] (h the larger distance from t_c to the window's ends), the Legendre basis P_0..P_p is
evaluated by its three-term recurrence, the (p+1)² normal equations are solved by Cholesky, and
the j-th derivative at u₀ = (t_i − t_c)/h comes from the derivative recurrence
P_{l+1}^{(j)} = P_{l−1}^{(j)} + (2l+1) P_l^{(j−1)}, divided by h^j. The same linear algebra as
the batched numpy version (:func:`polyfit.fit_at`), without its per-call arrays of
(b, 2m+1, p+1) and per-system LAPACK calls; results agree to rounding.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True, inline="always")
def _legendre(u: float, p: int, jmax: int, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[j, l] = P_l^{(j)}(u) for j ≤ jmax, l ≤ p."""
    for j in range(jmax + 1):
        for ell in range(p + 1):
            out[j, ell] = 0.0
    out[0, 0] = 1.0
    if p >= 1:
        out[0, 1] = u
        if jmax >= 1:
            out[1, 1] = 1.0
    for ell in range(1, p):
        out[0, ell + 1] = ((2 * ell + 1) * u * out[0, ell] - ell * out[0, ell - 1]) / (ell + 1)
        for j in range(1, jmax + 1):
            out[j, ell + 1] = out[j, ell - 1] + (2 * ell + 1) * out[j - 1, ell]


@nb.njit(cache=True, nogil=True, inline="always")
def _cholesky_solve(g: np.ndarray, b: np.ndarray, k: int, ncol: int) -> bool:  # pragma: no cover
    """Solve g y = b in place (g (k, k) SPD, overwritten by its factor; b (k, ncol) → y).
    False if g is not positive definite."""
    for c in range(k):
        s = g[c, c]
        for q in range(c):
            s -= g[c, q] * g[c, q]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        g[c, c] = d
        for r in range(c + 1, k):
            s = g[r, c]
            for q in range(c):
                s -= g[r, q] * g[c, q]
            g[r, c] = s / d
    for col in range(ncol):
        for r in range(k):
            s = b[r, col]
            for q in range(r):
                s -= g[r, q] * b[q, col]
            b[r, col] = s / g[r, r]
        for r in range(k - 1, -1, -1):
            s = b[r, col]
            for q in range(r + 1, k):
                s -= g[q, r] * b[q, col]
            b[r, col] = s / g[r, r]
    return True


@nb.njit(cache=True, nogil=True)
def _window(t: np.ndarray, c: int, m: int, phi: np.ndarray, tmp: np.ndarray,
            p: int) -> float:  # pragma: no cover - compiled
    """Fill phi (2m+1, p+1) with the basis at the window of centre c; returns h (s)."""
    tc = t[c]
    h = max(t[c + m] - tc, tc - t[c - m])
    for k in range(2 * m + 1):
        _legendre((t[c - m + k] - tc) / h, p, 0, tmp)
        for ell in range(p + 1):
            phi[k, ell] = tmp[0, ell]
    return h


@nb.njit(cache=True, nogil=True)
def fit_at_kernel(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int,
                  p: int, jmax: int) -> np.ndarray:  # pragma: no cover - compiled
    """(b, jmax+1, 3) derivatives at ``at`` of the degree-p fits over the windows centred at
    ``centres`` (NaN where the normal equations are singular)."""
    b = centres.size
    w = 2 * m + 1
    k = p + 1
    out = np.empty((b, jmax + 1, 3))
    phi = np.empty((w, k))
    tmp = np.empty((max(jmax, 0) + 1, k))
    g = np.empty((k, k))
    rhs = np.empty((k, 3))
    for i in range(b):
        c = centres[i]
        h = _window(t, c, m, phi, tmp, p)
        for r in range(k):
            for q in range(r + 1):
                s = 0.0
                for kk in range(w):
                    s += phi[kk, r] * phi[kk, q]
                g[r, q] = s
                g[q, r] = s
            for d in range(3):
                s = 0.0
                for kk in range(w):
                    s += phi[kk, r] * x[c - m + kk, d]
                rhs[r, d] = s
        if not _cholesky_solve(g, rhs, k, 3):
            out[i] = np.nan
            continue
        _legendre((t[at[i]] - t[c]) / h, p, jmax, tmp)
        scale = 1.0
        for j in range(jmax + 1):
            for d in range(3):
                s = 0.0
                for ell in range(k):
                    s += tmp[j, ell] * rhs[ell, d]
                out[i, j, d] = s / scale
            scale *= h
    return out


@nb.njit(cache=True, nogil=True)
def fit_weights_kernel(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                       j: int) -> np.ndarray:  # pragma: no cover - compiled
    """(b, 2m+1) weights (1/s^j) of the j-th derivative at ``at`` of the degree-p fits over the
    windows centred at ``centres``: dⱼᵀ G⁻¹ Φᵀ (NaN where G is singular)."""
    b = centres.size
    w = 2 * m + 1
    k = p + 1
    out = np.empty((b, w))
    phi = np.empty((w, k))
    tmp = np.empty((j + 1, k))
    g = np.empty((k, k))
    y = np.empty((k, 1))
    for i in range(b):
        c = centres[i]
        h = _window(t, c, m, phi, tmp, p)
        for r in range(k):
            for q in range(r + 1):
                s = 0.0
                for kk in range(w):
                    s += phi[kk, r] * phi[kk, q]
                g[r, q] = s
                g[q, r] = s
        _legendre((t[at[i]] - t[c]) / h, p, j, tmp)
        for ell in range(k):
            y[ell, 0] = tmp[j, ell]
        if not _cholesky_solve(g, y, k, 1):
            out[i] = np.nan
            continue
        hj = h**j
        for kk in range(w):
            s = 0.0
            for ell in range(k):
                s += phi[kk, ell] * y[ell, 0]
            out[i, kk] = s / hj
    return out
