"""Compiled local fits of every sample's standard window with the samples inner (SIMD lanes).

The same Stieltjes recurrence as :func:`local_fit._orthonormal` and
:mod:`.local_fit_kernels`, but for :data:`LANES` consecutive samples at once: every array is
laid out (…, window sample, lane) with the lane (sample) index innermost, so each step of the
recurrence and each sum over the window is an element-wise operation across lanes, which the
compiler turns into vector instructions without reordering any sample's own sums (each lane
runs the operations of one window in the order of the scalar kernels). Windows are the
standard ones: sample i's window of 2m+1 samples is centred at clip(i, m, N − 1 − m).

:func:`lane_fits_kernel` gives the fits of several (degree, order) columns on one half-width from
one recurrence (the bases are nested: a degree p' ≤ p fit is the first p'+1 terms of the
degree-p projection), written coordinate-major into the caller's array, and optionally the
scaled basis derivative rows q_l^{(j)}(u₀)/h^j of every sample (the standard errors' Gram
matrices on one window are sums of their products; :func:`local_fit.derivative_rows`).
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit

LANES = 64
"""Samples per lane block (the (p+1, 2m+1, LANES) basis of a block stays in the L1/L2 cache)."""


@lazy_jit(cache=True, error_model="numpy")
def _lane_times(t, at, s, nb, m, u, u0, h, bad):  # pragma: no cover - compiled
    """For the samples at[s..s+nb−1]: u (2m+1, LANES) = (t − t_c)/h, u₀ (LANES,), h (LANES,);
    resets ``bad`` (no degree vanished)."""
    n = t.size
    for b in range(nb):
        i = at[s + b]
        c = min(max(i, m), n - 1 - m)
        tc = t[c]
        hh = max(t[c + m] - tc, tc - t[c - m])
        h[b] = hh
        u0[b] = (t[i] - tc) / hh
        bad[b] = n + 1
        for k in range(2 * m + 1):
            u[k, b] = (t[c - m + k] - tc) / hh


@lazy_jit(cache=True, error_model="numpy")
def _lane_positions(x, at, s, nb, m, xw):  # pragma: no cover - compiled
    """xw (3, 2m+1, LANES): the positions of the samples at[s..s+nb−1]'s windows relative to
    their centres."""
    n = x.shape[0]
    for b in range(nb):
        c = min(max(at[s + b], m), n - 1 - m)
        for k in range(2 * m + 1):
            for d in range(3):
                xw[d, k, b] = x[c - m + k, d] - x[c, d]


@lazy_jit(cache=True, error_model="numpy")
def _lane_recurrence(u, u0, q, qd, nb, p, acc, a_prev, bad):  # pragma: no cover - compiled
    """q (p+1, 2m+1, LANES) and qd (J+1, p+1, LANES) of nb lanes by the three-term recurrence
    from q_0 = 1/√w (the operations of :func:`local_fit_kernels._recurrence` per lane); ``bad``
    (LANES,) int gets the lowest degree whose polynomial vanished in each lane (fewer distinct
    times; callers write NaN for the fits of that degree and above)."""
    w = u.shape[0]
    jmax = qd.shape[0] - 1
    q0 = 1.0 / math.sqrt(w)
    for k in range(w):
        for b in range(nb):
            q[0, k, b] = q0
    for j in range(jmax + 1):
        for ell in range(p + 1):
            for b in range(nb):
                qd[j, ell, b] = 0.0
    for b in range(nb):
        qd[0, 0, b] = q0
    for ell in range(p):
        for b in range(nb):
            acc[b] = 0.0
        for k in range(w):
            for b in range(nb):
                acc[b] += u[k, b] * q[ell, k, b] * q[ell, k, b]
        for k in range(w):
            for b in range(nb):
                q[ell + 1, k, b] = u[k, b] * q[ell, k, b] - acc[b] * q[ell, k, b]
        if ell:
            for k in range(w):
                for b in range(nb):
                    q[ell + 1, k, b] -= a_prev[b] * q[ell - 1, k, b]
        for j in range(jmax, -1, -1):
            for b in range(nb):
                dv = (u0[b] - acc[b]) * qd[j, ell, b]
                if j:
                    dv += j * qd[j - 1, ell, b]
                if ell:
                    dv -= a_prev[b] * qd[j, ell - 1, b]
                qd[j, ell + 1, b] = dv
        for b in range(nb):
            acc[b] = 0.0
        for k in range(w):
            for b in range(nb):
                acc[b] += q[ell + 1, k, b] * q[ell + 1, k, b]
        for b in range(nb):
            an = math.sqrt(acc[b])
            if not an > 0.0:
                bad[b] = min(bad[b], ell + 1)
                an = 1.0
            a_prev[b] = an
        for k in range(w):
            for b in range(nb):
                q[ell + 1, k, b] /= a_prev[b]
        for j in range(jmax + 1):
            for b in range(nb):
                qd[j, ell + 1, b] /= a_prev[b]


@lazy_jit(cache=True, error_model="numpy")
def lane_fits_kernel(t, x, at, m, p, degs, js, dest, out, rows, coefs, bads):  # pragma: no cover - compiled
    """out[dest[k], :, i] (3,) = the order-js[k] derivative (L/s^j) at sample at[i] of the
    degree-degs[k] fit over its standard window (2m+1 samples centred at clip(at[i], m, N − 1 − m)),
    degs[k] ≤ p; x (N, 3) positions; NaN where a window has fewer than degs[k] + 1 distinct
    times. Optional outputs (samples last; pass an empty last axis to skip): ``rows``
    (J+1, p+1, b) the scaled basis derivative rows q_l^{(j)}(u₀)/h^j (1/s^j), ``coefs``
    (p+1, 3, b) the projections q_l·(x − x_c) (L), ``bads`` (b,) the lowest degree whose
    polynomial vanished (> p: none; rows and coefficients of such windows are not NaN-masked)."""
    n = t.size
    w = 2 * m + 1
    jmax = 0
    for j in js:
        jmax = max(jmax, j)
    if rows.shape[2]:
        jmax = max(jmax, rows.shape[0] - 1)
    u = np.empty((w, LANES))
    u0 = np.empty(LANES)
    h = np.empty(LANES)
    xw = np.empty((3, w, LANES))
    q = np.empty((p + 1, w, LANES))
    qd = np.empty((jmax + 1, p + 1, LANES))
    coef = np.empty((p + 1, 3, LANES))
    acc = np.empty(LANES)
    a_prev = np.empty(LANES)
    bad = np.empty(LANES, dtype=np.int64)
    scale = np.empty(LANES)
    for s in range(0, at.size, LANES):
        nb = min(LANES, at.size - s)
        _lane_times(t, at, s, nb, m, u, u0, h, bad)
        _lane_recurrence(u, u0, q, qd, nb, p, acc, a_prev, bad)
        if degs.size or coefs.shape[2]:
            _lane_positions(x, at, s, nb, m, xw)
            _lane_coefficients(q, xw, nb, p, acc, coef)
        for kk in range(degs.size):
            j = js[kk]
            for b in range(nb):
                scale[b] = h[b] ** j
            for d in range(3):
                for b in range(nb):
                    acc[b] = 0.0
                for ell in range(degs[kk] + 1):
                    for b in range(nb):
                        acc[b] += qd[j, ell, b] * coef[ell, d, b]
                for b in range(nb):
                    v = acc[b] / scale[b]
                    if j == 0:
                        v += x[min(max(at[s + b], m), n - 1 - m), d]
                    out[dest[kk], d, s + b] = math.nan if bad[b] <= degs[kk] else v
        if rows.shape[2]:
            for j in range(rows.shape[0]):
                for b in range(nb):
                    scale[b] = h[b] ** j
                for ell in range(p + 1):
                    for b in range(nb):
                        rows[j, ell, s + b] = qd[j, ell, b] / scale[b]
        if coefs.shape[2]:
            for ell in range(p + 1):
                for d in range(3):
                    for b in range(nb):
                        coefs[ell, d, s + b] = coef[ell, d, b]
        if bads.size:
            for b in range(nb):
                bads[s + b] = bad[b]


@lazy_jit(cache=True, error_model="numpy")
def _lane_coefficients(q, xw, nb, p, acc, coef):  # pragma: no cover - compiled
    """coef (p+1, 3, LANES) = q_l · (x − x_c) per lane (each lane's sum in window order)."""
    w = q.shape[1]
    for ell in range(p + 1):
        for d in range(3):
            for b in range(nb):
                acc[b] = 0.0
            for k in range(w):
                for b in range(nb):
                    acc[b] += q[ell, k, b] * xw[d, k, b]
            for b in range(nb):
                coef[ell, d, b] = acc[b]


@lazy_jit(cache=True, error_model="numpy")
def lane_gram_kernel(t, at, cm, cp, cj, pa, pb, out):  # pragma: no cover - compiled
    """out[k, i] = ⟨W_pa[k], W_pb[k]⟩ (1/s^(j_a + j_b)) at sample at[i] for pairs of columns c
    (the order-cj[c] weights of the degree-cp[c] fit over the standard window of half-width cm[c]
    of each sample), the windows of different half-widths aligned by sample (nested: the
    standard windows of the smaller half-width lie inside the larger's). Each half-width's basis
    once per sample, its columns' weights Σ_l q_l^{(j)}(u₀)/h^j q_l placed in the largest
    window's frame; NaN where a window is singular at a column's degree. The bases of every
    half-width live in two buffers allocated once per call (not per block), as contiguous arrays
    (strided views of one (p+1, 2m+1, LANES) array measured ~1.3× slower: not vectorised)."""
    n = t.size
    ncol = cm.size
    mbig = 0
    pbig = 0
    jbig = 0
    for c in range(ncol):
        mbig = max(mbig, cm[c])
        pbig = max(pbig, cp[c])
        jbig = max(jbig, cj[c])
    wbig = 2 * mbig + 1
    weights = np.empty((ncol, wbig, LANES))
    q_buf = np.empty((pbig + 1) * wbig * LANES)  # every half-width's basis in these buffers
    qd_buf = np.empty((jbig + 1) * (pbig + 1) * LANES)
    u = np.empty((wbig, LANES))
    u0 = np.empty(LANES)
    h = np.empty(LANES)
    acc = np.empty(LANES)
    a_prev = np.empty(LANES)
    bad = np.empty(LANES, dtype=np.int64)
    offs = np.empty(LANES, dtype=np.int64)
    for s in range(0, at.size, LANES):
        nb = min(LANES, at.size - s)
        weights[:] = 0.0
        for c0 in range(ncol):
            m = cm[c0]
            first = True
            for c in range(c0):
                if cm[c] == m:
                    first = False
            if not first:  # this half-width's basis was done with an earlier column
                continue
            p = 0
            jmax = 0
            for c in range(ncol):
                if cm[c] == m:
                    p = max(p, cp[c])
                    jmax = max(jmax, cj[c])
            w = 2 * m + 1
            q = q_buf[:(p + 1) * w * LANES].reshape((p + 1, w, LANES))  # contiguous (vectorised)
            qd = qd_buf[:(jmax + 1) * (p + 1) * LANES].reshape((jmax + 1, p + 1, LANES))
            _lane_times(t, at, s, nb, m, u, u0, h, bad)
            _lane_recurrence(u[:w], u0, q, qd, nb, p, acc, a_prev, bad)
            for c in range(ncol):
                if cm[c] != m:
                    continue
                j = cj[c]
                for b in range(nb):
                    i = at[s + b]
                    offs[b] = (min(max(i, m), n - 1 - m) - m) - (min(max(i, mbig), n - 1 - mbig) - mbig)
                    a_prev[b] = h[b] ** j  # the scale (the norms are no longer needed)
                for ell in range(cp[c] + 1):
                    for b in range(nb):
                        acc[b] = qd[j, ell, b] / a_prev[b]
                    one = True
                    for b in range(nb):
                        one = one and offs[b] == offs[0]
                    if one:  # e.g. the interior: one offset for the block
                        o = offs[0]
                        for k in range(w):
                            for b in range(nb):
                                weights[c, o + k, b] += q[ell, k, b] * acc[b]
                    else:
                        for b in range(nb):
                            for k in range(w):
                                weights[c, offs[b] + k, b] += q[ell, k, b] * acc[b]
                for b in range(nb):
                    if bad[b] <= cp[c]:
                        for k in range(w):
                            weights[c, offs[b] + k, b] = math.nan
        for k2 in range(pa.size):
            for b in range(nb):
                acc[b] = 0.0
            for k in range(wbig):
                for b in range(nb):
                    acc[b] += weights[pa[k2], k, b] * weights[pb[k2], k, b]
            for b in range(nb):
                out[k2, s + b] = acc[b]
