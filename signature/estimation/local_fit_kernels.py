"""Compiled per-window kernels of the non-uniform local fits (:mod:`signature.estimation.local_fit`).

The same Stieltjes recurrence as :func:`local_fit._orthonormal`, one window at a time: for sample
i with window centre c the times map to u = (t − t_c)/h on [−1, 1], the window's orthonormal
polynomials q_0..q_p follow the three-term recurrence and their derivatives at u₀ = (t_i − t_c)/h
the differentiated one. Sequential per window (each degree needs the previous two), so a
scalar loop compiled by numba (:mod:`signature.lazy_jit`) beats numpy's (basis, window, block)
array operations by an order of magnitude; below :data:`MIN_WORK` (≈ the work whose numpy time
equals numba's import and cached load) :mod:`local_fit` keeps its numpy path and numba is not
imported. Values agree with the numpy path to rounding (tests/signature/test_local_fit.py).

Work of a call: windows × (2m+1) × (p+1).
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit

MIN_WORK = 10_000_000
"""Windows × window length × (degree + 1) from which the compiled kernels run (measured in
bench/bench_describe_speed.py: the numpy path costs ~0.5 µs per unit of 100, numba's import and
cached load ~0.5–1 s of CPU)."""


ENABLED = True
"""False keeps every call on the numpy path (for measuring the two against each other)."""


def work(centres: np.ndarray, m: int, p: int) -> int:
    """The work of a call over ``centres`` with half-width m and degree p (:data:`MIN_WORK`)."""
    return int(centres.size) * (2 * m + 1) * (p + 1)


@lazy_jit(cache=True, error_model="numpy")
def _basis(t, c, a, m, p, jmax, u, q, qd):  # pragma: no cover - compiled
    """Fill q (p+1, 2m+1) and qd (jmax+1, p+1) of the window centred at sample c, evaluated at
    sample a; returns h (s), or NaN if the window has fewer than p+1 distinct times."""
    w = 2 * m + 1
    tc = t[c]
    h = max(t[c + m] - tc, tc - t[c - m])
    for k in range(w):
        u[k] = (t[c - m + k] - tc) / h
    u0 = (t[a] - tc) / h  # divisions throughout, as the numpy path (closer to its bits)
    q0 = 1.0 / math.sqrt(w)
    for k in range(w):
        q[0, k] = q0
    for j in range(jmax + 1):
        for ell in range(p + 1):
            qd[j, ell] = 0.0
    qd[0, 0] = q0
    a_prev = 0.0
    bad = False
    for ell in range(p):
        b_l = 0.0
        for k in range(w):
            b_l += u[k] * q[ell, k] * q[ell, k]
        norm2 = 0.0
        for k in range(w):
            v = u[k] * q[ell, k] - b_l * q[ell, k]
            if ell:
                v -= a_prev * q[ell - 1, k]
            q[ell + 1, k] = v
            norm2 += v * v
        for j in range(jmax, -1, -1):
            dv = (u0 - b_l) * qd[j, ell]
            if j:
                dv += j * qd[j - 1, ell]
            if ell:
                dv -= a_prev * qd[j, ell - 1]
            qd[j, ell + 1] = dv
        an = math.sqrt(norm2)
        if not an > 0.0:
            bad = True
            an = 1.0
        for k in range(w):
            q[ell + 1, k] /= an
        for j in range(jmax + 1):
            qd[j, ell + 1] /= an
        a_prev = an
    return math.nan if bad else h


@lazy_jit(cache=True, error_model="numpy")
def weights_kernel(t, centres, at, m, p, js, out):  # pragma: no cover - compiled
    """out (b, len(js), 2m+1) = Σ_l qd_{j,l} q_l / h^j per window (:func:`local_fit.fit_weights`)."""
    w = 2 * m + 1
    jmax = 0
    for j in js:
        jmax = max(jmax, j)
    u = np.empty(w)
    q = np.empty((p + 1, w))
    qd = np.empty((jmax + 1, p + 1))
    r = np.empty(p + 1)
    for i in range(centres.size):
        h = _basis(t, centres[i], at[i], m, p, jmax, u, q, qd)
        if math.isnan(h):  # a singular window
            out[i] = math.nan
            continue
        for jj in range(js.size):
            j = js[jj]
            scale = h ** j
            for ell in range(p + 1):
                r[ell] = qd[j, ell] / scale
            for k in range(w):
                acc = 0.0
                for ell in range(p + 1):
                    acc += q[ell, k] * r[ell]
                out[i, jj, k] = acc


@lazy_jit(cache=True, error_model="numpy")
def apply_kernel(x, centres, m, weights, out):  # pragma: no cover - compiled
    """out (b, J, 3) = Σ_k weights[i, j, k] (x[c−m+k] − x_c) (+ x_c for j = 0) per window
    (:func:`local_fit.fit_at` from stored weights)."""
    for i in range(centres.size):
        c = centres[i]
        for j in range(weights.shape[1]):
            for d in range(3):
                acc = 0.0
                for k in range(2 * m + 1):
                    acc += weights[i, j, k] * (x[c - m + k, d] - x[c, d])
                out[i, j, d] = acc + x[c, d] if j == 0 else acc


@lazy_jit(cache=True, error_model="numpy")
def _coefficients(x, c, m, p, q, coef):  # pragma: no cover - compiled
    """coef (p+1, 3) = q_l · (x − x_c) over the window centred at sample c."""
    w = 2 * m + 1
    for ell in range(p + 1):
        for d in range(3):
            s = 0.0
            for k in range(w):
                s += q[ell, k] * (x[c - m + k, d] - x[c, d])
            coef[ell, d] = s


@lazy_jit(cache=True, error_model="numpy")
def fits_kernel(t, x, centres, at, m, p, jmax, first, out):  # pragma: no cover - compiled
    """out (p+1−first, b, jmax+1, 3): row p' − first the derivatives at ``at`` of the degree-p'
    fits, first ≤ p' ≤ p (:func:`local_fit.fits_by_degree`: first = 0; :func:`local_fit.fit_at`:
    first = p)."""
    w = 2 * m + 1
    u = np.empty(w)
    q = np.empty((p + 1, w))
    qd = np.empty((jmax + 1, p + 1))
    coef = np.empty((p + 1, 3))
    for i in range(centres.size):
        c = centres[i]
        h = _basis(t, c, at[i], m, p, jmax, u, q, qd)
        if math.isnan(h):
            out[:, i] = math.nan
            continue
        _coefficients(x, c, m, p, q, coef)
        for j in range(jmax + 1):
            scale = h ** j
            for d in range(3):
                acc = x[c, d] if j == 0 else 0.0
                for ell in range(p + 1):
                    acc += qd[j, ell] * coef[ell, d] / scale
                    if ell >= first:
                        out[ell - first, i, j, d] = acc
