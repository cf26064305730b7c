"""Local least-squares polynomial fits against non-uniform times, batched over samples.

For sample i with window centre c (2m+1 samples) the times are mapped to u = (t − t_c)/h on
[−1, 1] (h the larger distance from t_c to the window's ends). The window's discrete
orthonormal polynomials q_0..q_p (orthonormal over its 2m+1 samples) come from the Stieltjes
three-term recurrence, O(p·m) per window instead of the O(p²·m) of normal equations; the fit of
degree p is then Σ_l (q_l·x) q_l, and its j-th derivative at u₀ = (t_i − t_c)/h is
Σ_l (q_l·x) q_l^{(j)}(u₀) / h^j, the rows q_l^{(j)}(u₀) following the differentiated recurrence.

Every step is one numpy operation over a block of samples: arrays are laid out (p+1, …, B) with
the samples last, looping only over the p+1 basis indices. The batched ``np.linalg.solve``
versions (``polyfit.fit_at_reference``, ``uncertainty.fit_weights_at_reference``) are the
tests' reference; results agree to rounding (tests/signature/test_local_fit.py).
"""

from __future__ import annotations

import numpy as np

_BLOCK = 2048
"""Samples per block: the (p+1, 2m+1, block) basis of a block stays in the 2 MB L2 cache for
the usual windows (memory ∝ block × window × degree)."""


def _orthonormal(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                 jmax: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The windows' discrete orthonormal polynomials: q (p+1, 2m+1, B) at the windows' samples,
    their derivatives qd (jmax+1, p+1, B) at ``at`` (d/du, divide order j by h^j), and h (B,) (s).

    Stieltjes procedure on u = (t − t_c)/h, vectorised over the windows (samples last): the
    three-term recurrence q_{l+1} = ((u − b_l) q_l − a_l q_{l−1})/a_{l+1} with b_l = Σ u q_l²
    and a_{l+1} the norm, O(p·w) per window, and the same recurrence differentiated for the
    rows at u₀. The degree-p fit is Σ_l (q_l·x) q_l, so its derivative weights are
    Σ_l q_l qd_{j,l} (no normal equations); the first p'+1 rows are those of degree p' ≤ p.
    NaN where a window has fewer than p+1 distinct times."""
    idx = centres[None, :] + np.arange(-m, m + 1)[:, None]  # (w, B)
    tc = t[centres]
    h = np.maximum(t[centres + m] - tc, tc - t[centres - m])
    u = (t[idx] - tc) / h
    u0 = (t[at] - tc) / h
    w, b = u.shape
    q = np.empty((p + 1, w, b))
    qd = np.zeros((jmax + 1, p + 1, b))
    q[0] = 1.0 / np.sqrt(w)
    qd[0, 0] = 1.0 / np.sqrt(w)
    orders = np.arange(1, jmax + 1)[:, None]
    a_prev = np.zeros(b)
    bad = np.zeros(b, dtype=bool)
    for ell in range(p):
        uq = u * q[ell]
        b_l = np.einsum("wb,wb->b", uq, q[ell])
        v = q[ell + 1]
        np.subtract(uq, b_l * q[ell], out=v)
        dv = qd[:, ell + 1]
        np.multiply(u0 - b_l, qd[:, ell], out=dv)
        dv[1:] += orders * qd[:-1, ell]  # d^j(u q) = u q^(j) + j q^(j−1)
        if ell:
            v -= a_prev * q[ell - 1]
            dv -= a_prev * qd[:, ell - 1]
        a = np.sqrt(np.einsum("wb,wb->b", v, v))
        bad |= ~(a > 0.0)
        a = np.where(a > 0.0, a, 1.0)
        v /= a
        dv /= a
        a_prev = a
    if bad.any():
        q[:, :, bad] = np.nan
        qd[:, :, bad] = np.nan
    return q, qd, h


def _coefficients(x: np.ndarray, centres: np.ndarray, q: np.ndarray, m: int) -> np.ndarray:
    """(p+1, 3, B) projections q_l·(x − x_c) on the windows' orthonormal bases of the positions
    relative to each window's centre sample (the constant is in every fit's span, so only the
    position itself changes, by x_c: far from the origin this keeps the small local variation
    from cancelling against the offset)."""
    idx = centres[None, :] + np.arange(-m, m + 1)[:, None]
    xw = np.stack([xc[idx] - xc[centres] for xc in x.T])  # (3, w, B), contiguous
    return np.einsum("lwb,dwb->ldb", q, xw)


def fit_at(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
           jmax: int) -> np.ndarray:
    """(b, jmax+1, 3) derivatives (L/s^j) at samples ``at`` of the degree-p fits over the
    windows of 2m+1 samples centred at ``centres`` (NaN where a window's basis is singular)."""
    b = centres.size
    out = np.empty((b, jmax + 1, 3))
    scale = np.arange(jmax + 1)[:, None, None]
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, ab, m, p, jmax)
        res = np.einsum("jlb,ldb->jdb", qd, _coefficients(x, cb, q, m)) / h[None, None, :] ** scale
        res[0] += x[cb].T
        out[s:s + _BLOCK] = res.transpose(2, 0, 1)
    return out


def fits_by_degree(t: np.ndarray, x: np.ndarray, centres: np.ndarray, m: int, p: int,
                   jmax: int) -> np.ndarray:
    """(p+1, b, jmax+1, 3): row p' holds the derivatives (L/s^j) at the ``centres`` of the
    degree-p' fits over their 2m+1-sample windows, for every p' ≤ p at once (the bases are
    nested, so each degree adds one term of the same projection: one recurrence per window
    serves every degree, like :mod:`signature.estimation.ortho` for uniform times)."""
    b = centres.size
    out = np.empty((p + 1, b, jmax + 1, 3))
    scale = np.arange(jmax + 1)[None, :, None, None]
    for s in range(0, b, _BLOCK):
        cb = centres[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, cb, m, p, jmax)
        terms = np.einsum("jlb,ldb->ljdb", qd, _coefficients(x, cb, q, m)) / h ** scale
        terms[0, 0] += x[cb].T
        out[:, s:s + _BLOCK] = np.cumsum(terms, axis=0).transpose(0, 3, 1, 2)
    return out


def fit_weights(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                js: tuple[int, ...]) -> np.ndarray:
    """(b, len(js), 2m+1) weights (1/s^j) of the derivatives ``js`` at ``at`` of the degree-p
    fits over the windows centred at ``centres``: Σ_l qd_{j,l} q_l with the windows'
    orthonormal polynomials (:func:`_orthonormal`; NaN where a window's basis is singular)."""
    b = centres.size
    js_a = np.asarray(js, dtype=np.int64)
    out = np.empty((b, js_a.size, 2 * m + 1))
    for s in range(0, b, _BLOCK):
        cb, ab = centres[s:s + _BLOCK], at[s:s + _BLOCK]
        q, qd, h = _orthonormal(t, cb, ab, m, p, int(js_a.max()))
        rows = qd[js_a] / h[None, None, :] ** js_a[:, None, None]  # (len(js), p+1, B)
        out[s:s + _BLOCK] = np.einsum("lwb,jlb->jwb", q, rows).transpose(2, 0, 1)
    return out
