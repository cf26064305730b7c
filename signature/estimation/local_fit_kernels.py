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
from trajsig.signature.estimation.weight_store import active_store
from trajsig.signature.lazy_jit import lazy_jit

MIN_WORK = 10_000_000
"""Windows × window length × (degree + 1) from which the compiled kernels run (measured in
bench/bench_describe_speed.py: the numpy path costs ~0.5 µs per unit of 100, numba's import and
cached load ~0.5–1 s of CPU)."""


ENABLED = True
"""False keeps every call on the numpy path (for measuring the two against each other)."""


def work(windows: int | np.ndarray, m: int, p: int) -> int:
    """The work (:data:`MIN_WORK`) of a call over ``windows`` windows (a count, or the array of
    their centres) with half-width m and degree p: windows × (2m+1) × (p+1)."""
    b = windows.size if isinstance(windows, np.ndarray) else windows
    return int(b) * (2 * m + 1) * (p + 1)


@lazy_jit(cache=True, error_model="numpy")
def _window(t, c, a, m, u):  # pragma: no cover - compiled
    """u (2m+1,) = (t − t_c)/h over the window centred at sample c; returns h (s) and
    u₀ = (t_a − t_c)/h."""
    tc = t[c]
    h = max(t[c + m] - tc, tc - t[c - m])
    for k in range(2 * m + 1):
        u[k] = (t[c - m + k] - tc) / h
    return h, (t[a] - tc) / h  # divisions throughout, as the numpy path (closer to its bits)


@lazy_jit(cache=True, error_model="numpy")
def _recurrence(u, u0, q, qd, a_prev, first, last):  # pragma: no cover - compiled
    """q[l+1] (2m+1,) and qd[:, l+1] for l = first..last−1 in place from q[first] (and, when
    first > 0, q[first−1] and a_prev the norm of q[first] before normalisation); returns the last
    norm and whether a polynomial vanished (fewer distinct times than the degree needs)."""
    w = u.size
    jmax = qd.shape[0] - 1
    bad = False
    for ell in range(first, last):
        b_l = 0.0
        for k in range(w):
            b_l += u[k] * q[ell, k] * q[ell, k]
        for k in range(w):  # the same operations as the numpy path, in its order
            q[ell + 1, k] = u[k] * q[ell, k] - b_l * q[ell, k]
        if ell:
            for k in range(w):
                q[ell + 1, k] -= a_prev * q[ell - 1, k]
        norm2 = 0.0
        for k in range(w):
            norm2 += q[ell + 1, k] * q[ell + 1, k]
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
    return a_prev, bad


@lazy_jit(cache=True, error_model="numpy")
def _start(w, q, qd):  # pragma: no cover - compiled
    """q_0 = 1/√w at the window's samples and its derivative rows (qd zeroed)."""
    q0 = 1.0 / math.sqrt(w)
    for k in range(w):
        q[0, k] = q0
    for j in range(qd.shape[0]):
        for ell in range(qd.shape[1]):
            qd[j, ell] = 0.0
    qd[0, 0] = q0


@lazy_jit(cache=True, error_model="numpy")
def _basis(t, c, a, m, p, jmax, u, q, qd):  # pragma: no cover - compiled
    """Fill q (p+1, 2m+1) and qd (jmax+1, p+1) of the window centred at sample c, evaluated at
    sample a; returns h (s), or NaN if the window has fewer than p+1 distinct times."""
    h, u0 = _window(t, c, a, m, u)
    _start(2 * m + 1, q, qd)
    _, bad = _recurrence(u, u0, q, qd, 0.0, 0, p)
    return math.nan if bad else h


@lazy_jit(cache=True, error_model="numpy")
def _combine(q, qd, h, j, first, last, acc):  # pragma: no cover - compiled
    """acc (2m+1,) = Σ_{l=first}^{last} q_l qd_{j,l} / h^j: the weights of derivative j (the
    degree-``last`` fit's when first = 0). Basis index outer, samples inner (contiguous rows of
    q); each sample's sum runs over l in increasing order, as before."""
    scale = h ** j
    acc[:] = 0.0
    for ell in range(first, last + 1):
        r = qd[j, ell] / scale
        for k in range(acc.size):
            acc[k] += q[ell, k] * r


@lazy_jit(cache=True, error_model="numpy")
def rows_kernel(t, centres, at, m, p, rows, tq, tqd, ta, tbad, p0, src_rows, src_tq, src_tqd,
                src_ta, src_tbad, x, fits):  # pragma: no cover - compiled
    """Every order's weights of the degree-p fit of sample s = at[i] (window centred at
    centres[i]) into rows[s] (N, J, 2m+1) (1/s^j), and the recurrence's tail — q_{p−1}, q_p into
    tq[s] (N, 2, 2m+1), their derivative rows into tqd[s] (N, J, 2), the last norm ta[s], the
    singular flag tbad[s] — the store's arrays (:class:`~.weight_store.FitEntry`) written in
    place. p0 < 0: the whole recurrence; p0 ≥ 0: continued from the tail of the degree-p0 fit on
    the same windows (the src_* arrays), its rows plus the terms p0+1..p. With fits (b, J, 3)
    (not empty) also the fits w·(x − x_c) (+ x_c for order 0) of positions x (N, 3) from those
    weights while they are in cache (:func:`_apply_one`: the same sums as :func:`apply_kernel`)."""
    w = 2 * m + 1
    nj = rows.shape[1]
    u = np.empty(w)
    q = np.empty((p + 1, w))
    qd = np.empty((nj, p + 1))
    acc = np.empty(w)
    for i in range(centres.size):
        s = at[i]
        h, u0 = _window(t, centres[i], s, m, u)
        if p0 < 0:
            _start(w, q, qd)
            a_prev, bad = _recurrence(u, u0, q, qd, 0.0, 0, p)
            first = 0
        else:
            for ll in range(2):
                for k in range(w):
                    q[p0 - 1 + ll, k] = src_tq[s, ll, k]
                for j in range(nj):
                    qd[j, p0 - 1 + ll] = src_tqd[s, j, ll]
            a_prev, bad = _recurrence(u, u0, q, qd, src_ta[s], p0, p)
            bad = bad or src_tbad[s]
            first = p0 + 1
        for j in range(nj):
            _combine(q, qd, h, j, first, p, acc)
            if p0 >= 0:
                for k in range(w):
                    acc[k] += src_rows[s, j, k]
            if bad:
                acc[:] = math.nan
            for k in range(w):
                rows[s, j, k] = acc[k]
        for ll in range(2):
            for k in range(w):
                tq[s, ll, k] = q[p - 1 + ll, k]
            for j in range(nj):
                tqd[s, j, ll] = qd[j, p - 1 + ll]
        ta[s] = a_prev
        tbad[s] = bad
        if fits.shape[0]:
            _apply_one(x, centres[i], m, rows[s], fits[i])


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
    acc = np.empty(w)
    for i in range(centres.size):
        h = _basis(t, centres[i], at[i], m, p, jmax, u, q, qd)
        if math.isnan(h):  # a singular window
            out[i] = math.nan
            continue
        for jj in range(js.size):
            _combine(q, qd, h, js[jj], 0, p, acc)
            for k in range(w):
                out[i, jj, k] = acc[k]


@lazy_jit(cache=True, error_model="numpy")
def _apply_one(x, c, m, weights, out):  # pragma: no cover - compiled
    """out (J, 3) = Σ_k weights[j, k] (x[c−m+k] − x_c) (+ x_c for j = 0): one window's fits from
    its weights (J, 2m+1); samples outer, so the 3J sums are independent (each in k order)."""
    out[:] = 0.0
    for k in range(2 * m + 1):
        for d in range(3):
            dx = x[c - m + k, d] - x[c, d]
            for j in range(weights.shape[0]):
                out[j, d] += weights[j, k] * dx
    for d in range(3):
        out[0, d] += x[c, d]


@lazy_jit(cache=True, error_model="numpy")
def apply_kernel(x, centres, m, weights, out):  # pragma: no cover - compiled
    """out (b, J, 3) = Σ_k weights[i, j, k] (x[c−m+k] − x_c) (+ x_c for j = 0) per window
    (:func:`local_fit.fit_at` from stored weights)."""
    for i in range(centres.size):
        _apply_one(x, centres[i], m, weights[i], out[i])


@lazy_jit(cache=True, error_model="numpy")
def _coefficients(x, c, m, first, last, q, coef):  # pragma: no cover - compiled
    """coef[l] (3,) = q_l · (x − x_c) over the window centred at sample c, l = first..last
    (samples outer: independent sums, each in sample order)."""
    for ell in range(first, last + 1):
        for d in range(3):
            coef[ell, d] = 0.0
    for k in range(2 * m + 1):
        for d in range(3):
            dx = x[c - m + k, d] - x[c, d]
            for ell in range(first, last + 1):
                coef[ell, d] += q[ell, k] * dx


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
        _coefficients(x, c, m, 0, p, q, coef)
        for j in range(jmax + 1):
            scale = h ** j
            for d in range(3):
                acc = x[c, d] if j == 0 else 0.0
                for ell in range(p + 1):
                    acc += qd[j, ell] * coef[ell, d] / scale
                    if ell >= first:
                        out[ell - first, i, j, d] = acc


@lazy_jit(cache=True, error_model="numpy")
def increment_kernel(t, x, centres, at, m, p, extra, js, tq, tqd, ta, tbad, has_tail,
                     diff, gain2):  # pragma: no cover - compiled
    """diff (len(js), b, 3) = Σ_{l=p+1}^{p+extra} (q_l·(x − x_c)) q_l^{(j)}(u₀)/h^j and gain2
    (len(js), b) = Σ_l (q_l^{(j)}(u₀)/h^j)² over the window centred at centres[i], evaluated at
    sample s = at[i] (:func:`local_fit.reference_increment`); the recurrence continues from the
    degree-p tail of sample s (tq, tqd, ta, tbad: :class:`~.weight_store.FitEntry`) where
    has_tail[s], else runs whole."""
    w = 2 * m + 1
    top = p + extra
    u = np.empty(w)
    q = np.empty((top + 1, w))
    qd = np.empty((tqd.shape[1], top + 1))
    coef = np.empty((top + 1, 3))
    for i in range(centres.size):
        c = centres[i]
        s = at[i]
        h, u0 = _window(t, c, s, m, u)
        if has_tail[s]:
            for ll in range(2):
                for k in range(w):
                    q[p - 1 + ll, k] = tq[s, ll, k]
                for j in range(qd.shape[0]):
                    qd[j, p - 1 + ll] = tqd[s, j, ll]
            _, bad = _recurrence(u, u0, q, qd, ta[s], p, top)
            bad = bad or tbad[s]
        else:
            _start(w, q, qd)
            _, bad = _recurrence(u, u0, q, qd, 0.0, 0, top)
        _coefficients(x, c, m, p + 1, top, q, coef)
        for jj in range(js.size):
            j = js[jj]
            scale = h ** j
            g = 0.0
            d0 = d1 = d2 = 0.0
            for ell in range(p + 1, top + 1):
                r = qd[j, ell] / scale
                g += r * r
                d0 += r * coef[ell, 0]
                d1 += r * coef[ell, 1]
                d2 += r * coef[ell, 2]
            if bad:
                g = d0 = d1 = d2 = math.nan
            gain2[jj, i] = g
            diff[jj, i, 0] = d0
            diff[jj, i, 1] = d1
            diff[jj, i, 2] = d2


def runs_compiled(b: int, m: int, p: int) -> bool:
    """Whether a call over b windows of half-width m and degree p runs the compiled kernels
    (this module): from :data:`MIN_WORK` on (:func:`work`), which also marks the active
    :func:`~signature.estimation.weight_store.shared_weights` scope, and every call inside a
    marked scope (by such a call or by a task, :func:`compile_for`): once one fit of a describe()
    call has paid numba's load, the rest of that call runs compiled too (e.g. its standard
    errors' blocks of 8192 samples after the fits of all N). The choice depends on the call and
    its describe() call only, never on what ran before in the process: the compiled and the
    numpy paths agree to rounding (≤ ~4e-12 of a channel's scale, not bit for bit), so a choice by
    process history would make the same call's values depend on it."""
    if not ENABLED:
        return False
    store = active_store()
    if work(b, m, p) >= MIN_WORK:
        if store is not None:
            store.compiled = True
        return True
    return store is not None and store.compiled


def compile_for(work: int) -> bool:
    """Whether a task of many calls with ``work`` in all (windows × window length × (degree + 1),
    :func:`work`) runs compiled: from
    :data:`~.local_fit_MIN_WORK` on the kernels are compiled and the active
    :func:`~signature.estimation.weight_store.shared_weights` scope is marked, so that its later
    calls (the rest of the describe() call) run compiled even where each alone is below the
    threshold; the task passes the answer to its own calls (``compiled`` of
    :func:`~.local_fit.fits_by_degree`)."""
    if not (ENABLED and work >= MIN_WORK):
        return False
    fits_kernel.compiled()
    weights_kernel.compiled()
    store = active_store()
    if store is not None:
        store.compiled = True
    return True
