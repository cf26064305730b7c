"""Local least-squares polynomial fits against non-uniform times, batched over samples.

For sample i with window centre c (2m+1 samples) the times are mapped to u = (t − t_c)/h on
[−1, 1] (h the larger distance from t_c to the window's ends), the Legendre basis P_0..P_p is
evaluated by its three-term recurrence, the (p+1)² normal equations are solved by Cholesky, and
the j-th derivative at u₀ = (t_i − t_c)/h comes from the derivative recurrence
P_{l+1}^{(j)} = P_{l−1}^{(j)} + (2l+1) P_l^{(j−1)}, divided by h^j.

Every step is one numpy operation over a block of samples: arrays are laid out (p+1, …, B) with
the samples last, the Cholesky factorisation and the triangular solves loop only over the p+1
basis indices. The batched ``np.linalg.solve`` versions (``polyfit.fit_at_reference``,
``uncertainty.fit_weights_at_reference``) are the tests' reference; results agree to rounding.
"""

from __future__ import annotations

import numpy as np

_BLOCK = 8192
"""Samples per block (memory ∝ block × window × degree)."""


def _legendre(u: np.ndarray, p: int, jmax: int) -> np.ndarray:
    """(jmax+1, p+1, *u.shape) with [j, l] = P_l^{(j)}(u)."""
    out = np.zeros((jmax + 1, p + 1, *u.shape))
    out[0, 0] = 1.0
    if p >= 1:
        out[0, 1] = u
        if jmax >= 1:
            out[1, 1] = 1.0
    for ell in range(1, p):
        out[0, ell + 1] = ((2 * ell + 1) * u * out[0, ell] - ell * out[0, ell - 1]) / (ell + 1)
        for j in range(1, jmax + 1):
            out[j, ell + 1] = out[j, ell - 1] + (2 * ell + 1) * out[j - 1, ell]
    return out


def _cholesky_solve(g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve g y = b per sample: g (k, k, B) symmetric positive definite, b (k, r, B); NaN where
    g is not positive definite."""
    k = g.shape[0]
    low = np.zeros_like(g)
    bad = np.zeros(g.shape[2], dtype=bool)
    for c in range(k):
        s = g[c, c] - np.sum(low[c, :c] ** 2, axis=0)
        bad |= ~(s > 0.0)
        d = np.sqrt(np.where(s > 0.0, s, 1.0))
        low[c, c] = d
        if c + 1 < k:
            low[c + 1:, c] = (g[c + 1:, c] - np.einsum("rqb,qb->rb", low[c + 1:, :c], low[c, :c])) / d
    y = np.empty_like(b)
    for r in range(k):
        y[r] = (b[r] - np.einsum("qb,qcb->cb", low[r, :r], y[:r])) / low[r, r]
    for r in range(k - 1, -1, -1):
        y[r] = (y[r] - np.einsum("qb,qcb->cb", low[r + 1:, r], y[r + 1:])) / low[r, r]
    y[:, :, bad] = np.nan
    return y


def _windows(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
             jmax: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Basis (p+1, 2m+1, B) at the windows' samples, their Gram matrices (p+1, p+1, B), the
    basis derivatives (jmax+1, p+1, B) at ``at`` and h (B,) (s)."""
    idx = centres[None, :] + np.arange(-m, m + 1)[:, None]  # (w, B)
    tc = t[centres]
    h = np.maximum(t[centres + m] - tc, tc - t[centres - m])
    phi = _legendre((t[idx] - tc) / h, p, 0)[0]  # (k, w, B)
    gram = np.einsum("rwb,qwb->rqb", phi, phi)
    return phi, gram, _legendre((t[at] - tc) / h, p, jmax), h


def fit_at(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
           jmax: int) -> np.ndarray:
    """(b, jmax+1, 3) derivatives (L/s^j) at samples ``at`` of the degree-p fits over the
    windows of 2m+1 samples centred at ``centres`` (NaN where the normal equations are
    singular)."""
    b = centres.size
    out = np.empty((b, jmax + 1, 3))
    scale = np.arange(jmax + 1)[:, None, None]
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        phi, gram, der, h = _windows(t, cb, ab, m, p, jmax)
        xw = x[cb[None, :] + np.arange(-m, m + 1)[:, None]]  # (w, B, 3)
        rhs = np.einsum("rwb,wbd->rdb", phi, xw)
        coef = _cholesky_solve(gram, rhs)  # (k, 3, B)
        res = np.einsum("jlb,ldb->jdb", der, coef) / h[None, None, :] ** scale
        out[s:s + _BLOCK] = res.transpose(2, 0, 1)
    return out


def fit_weights(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                js: tuple[int, ...]) -> np.ndarray:
    """(b, len(js), 2m+1) weights (1/s^j) of the derivatives ``js`` at ``at`` of the degree-p
    fits over the windows centred at ``centres``: dⱼᵀ G⁻¹ Φᵀ = (G⁻¹ dⱼ)ᵀ Φᵀ, one factorisation
    of G per window for all orders (NaN where G is singular)."""
    b = centres.size
    js_a = np.asarray(js, dtype=np.int64)
    out = np.empty((b, js_a.size, 2 * m + 1))
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        phi, gram, der, h = _windows(t, cb, ab, m, p, int(js_a.max()))
        y = _cholesky_solve(gram, der[js_a].transpose(1, 0, 2))  # (k, len(js), B)
        res = np.einsum("lwb,ljb->bjw", phi, y)
        out[s:s + _BLOCK] = res / h[:, None, None] ** js_a[None, :, None]
    return out
