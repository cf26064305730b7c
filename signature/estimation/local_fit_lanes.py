"""Compiled local fits of every sample's standard window with the samples inner (SIMD lanes).

The same Stieltjes recurrence as :func:`local_fit._orthonormal` and
:mod:`.local_fit_kernels`, but for :data:`LANES` consecutive samples at once: every array is
laid out (…, window sample, lane) with the lane (sample) index innermost, so each step of the
recurrence and each sum over the window is an element-wise operation across lanes, which the
compiler turns into vector instructions without reordering any sample's own sums. Windows are
the standard ones: sample i's window of 2m+1 samples is centred at clip(i, m, N − 1 − m).

:func:`lane_fits_kernel` gives the fits of several (degree, order) columns on one half-width from
one recurrence (the bases are nested: a degree p' ≤ p fit is the first p'+1 terms of the
degree-p projection), written coordinate-major into the caller's array, and optionally the
scaled basis derivative rows q_l^{(j)}(u₀)/h^j of every sample, or what the standard errors
need of the windows (the Gram matrices of pairs of columns, sums of products of those rows, and
the bias reference's increments) without keeping the rows. Its recurrence (:func:`_run_basis`)
makes fewer passes over the window than the scalar kernels' and multiplies by reciprocals, so
its values differ from theirs by rounding (docs/performance.md, nonuni21); a block of
consecutive interior samples reads its windows by slices across the lanes (:func:`_run_setup`).
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit

LANES = 64
"""Samples per lane block (the (p+1, 2m+1, LANES) basis of a block stays in the L1/L2 cache)."""


@lazy_jit(cache=True, error_model="numpy")
def _run_setup(t, xt, at, s, nb, m, u, u0, ih, xw, xc, bad, want_x):  # pragma: no cover - compiled
    """For the samples at[s..s+nb−1] of one lane block: u (2m+1, LANES) = (t − t_c)/h over their
    standard windows, u₀ (LANES,) = (t_i − t_c)/h, the reciprocal half-widths ih = 1/h (LANES,)
    (h the larger distance from t_c to the window's ends, s); resets ``bad`` (no degree
    vanished); with ``want_x`` also the windows' positions relative to their centres xw
    (3, 2m+1, LANES) from the coordinate rows xt (3, N) and the centres' own positions xc
    (3, LANES). A block of consecutive interior
    samples (every window centred on its sample) reads its windows by contiguous slices across
    the lanes (vectorised); the others lane by lane."""
    n = t.size
    w = 2 * m + 1
    i0 = at[s]
    run = i0 >= m and at[s + nb - 1] <= n - 1 - m
    for b in range(nb):
        run = run and at[s + b] == i0 + b
    if run:
        for b in range(nb):
            tc = t[i0 + b]
            ih[b] = 1.0 / max(t[i0 + b + m] - tc, tc - t[i0 + b - m])
            u0[b] = 0.0
            bad[b] = n + 1
        for k in range(w):
            for b in range(nb):
                u[k, b] = (t[i0 + b - m + k] - t[i0 + b]) * ih[b]
        if want_x:
            for d in range(3):
                for b in range(nb):
                    xc[d, b] = xt[d, i0 + b]
                for k in range(w):
                    for b in range(nb):
                        xw[d, k, b] = xt[d, i0 + b - m + k] - xt[d, i0 + b]
        return
    for b in range(nb):
        i = at[s + b]
        c = min(max(i, m), n - 1 - m)
        tc = t[c]
        ihh = 1.0 / max(t[c + m] - tc, tc - t[c - m])
        ih[b] = ihh
        u0[b] = (t[i] - tc) * ihh
        bad[b] = n + 1
        for k in range(w):
            u[k, b] = (t[c - m + k] - tc) * ihh
        if want_x:
            for d in range(3):
                xc[d, b] = xt[d, c]
                for k in range(w):
                    xw[d, k, b] = xt[d, c - m + k] - xt[d, c]


@lazy_jit(cache=True, error_model="numpy")
def _start_rows(w, nb, p, qd, lc):  # pragma: no cover - compiled
    """q_0 = 1/√w: its derivative rows qd[:, 0] (qd (J+1, p+1, LANES) zeroed) and leading
    coefficient lc[0] (an empty first axis of lc skips them); returns q_0."""
    q0 = 1.0 / math.sqrt(w)
    for j in range(qd.shape[0]):
        for ell in range(p + 1):
            for b in range(nb):
                qd[j, ell, b] = 0.0
    for b in range(nb):
        qd[0, 0, b] = q0
    if lc.shape[0] > 0:
        for b in range(nb):
            lc[0, b] = q0
    return q0


@lazy_jit(cache=True, error_model="numpy")
def _next_rows(u0, qd, nb, ell, acc, nrm, a_prev, bad, lc):  # pragma: no cover - compiled
    """One step of the differentiated recurrence at u₀: qd[:, ell+1] from b_l = ``acc``, the
    previous norm ``a_prev`` and the squared norm ``nrm`` of the new (unnormalised) polynomial;
    then a_prev = its norm, nrm = its reciprocal (1 where it vanished: ``bad`` gets ell + 1),
    qd[:, ell+1] and lc[ell+1] normalised."""
    jmax = qd.shape[0] - 1
    for j in range(min(jmax, ell + 1), -1, -1):  # q_{l+1}^{(j)} = 0 for j > l + 1
        if j and ell:
            for b in range(nb):
                qd[j, ell + 1, b] = ((u0[b] - acc[b]) * qd[j, ell, b] + j * qd[j - 1, ell, b]
                                     - a_prev[b] * qd[j, ell - 1, b])
        elif j:
            for b in range(nb):
                qd[j, ell + 1, b] = (u0[b] - acc[b]) * qd[j, ell, b] + j * qd[j - 1, ell, b]
        elif ell:
            for b in range(nb):
                qd[0, ell + 1, b] = (u0[b] - acc[b]) * qd[0, ell, b] - a_prev[b] * qd[0, ell - 1, b]
        else:
            for b in range(nb):
                qd[0, 1, b] = (u0[b] - acc[b]) * qd[0, 0, b]
    for b in range(nb):
        an = math.sqrt(nrm[b])
        ok = an > 0.0
        if not ok:
            bad[b] = min(bad[b], ell + 1)
        an = an if ok else 1.0
        a_prev[b] = an
        nrm[b] = 1.0 / an
    if lc.shape[0] > 0:
        for b in range(nb):
            lc[ell + 1, b] = lc[ell, b] * nrm[b]
    for j in range(min(jmax, ell + 1) + 1):
        for b in range(nb):
            qd[j, ell + 1, b] *= nrm[b]


@lazy_jit(cache=True, error_model="numpy")
def _run_basis(u, u0, q, qd, nb, p, acc, nrm, a_prev, bad, lc):  # pragma: no cover - compiled
    """q (p+1, 2m+1, LANES) and qd (J+1, p+1, LANES) of nb lanes by the three-term recurrence
    from q_0 = 1/√w (the operations of :func:`local_fit_kernels._recurrence` per lane, with fewer
    passes over the (2m+1, LANES) rows: the next polynomial and its squared norm in one pass,
    (u − b_l)·q_l for u·q_l − b_l·q_l, the normalisation a multiplication by the reciprocal
    norm; rounding differs from the scalar kernels' by a few units in the last place); ``bad``
    (LANES,) int gets the lowest degree whose polynomial vanished in each lane (fewer distinct
    times; callers write NaN for the fits of that degree and above), ``a_prev`` the last norms,
    ``lc`` (p+1, LANES) the leading coefficients of q_0..q_p in u (an empty first axis skips
    them)."""
    w = u.shape[0]
    q0 = _start_rows(w, nb, p, qd, lc)
    for k in range(w):
        for b in range(nb):
            q[0, k, b] = q0
    for ell in range(p):
        for b in range(nb):
            acc[b] = 0.0
            nrm[b] = 0.0
        for k in range(w):
            for b in range(nb):
                acc[b] += u[k, b] * q[ell, k, b] * q[ell, k, b]
        if ell:
            for k in range(w):
                for b in range(nb):
                    v = (u[k, b] - acc[b]) * q[ell, k, b] - a_prev[b] * q[ell - 1, k, b]
                    q[ell + 1, k, b] = v
                    nrm[b] += v * v
        else:
            for k in range(w):
                for b in range(nb):
                    v = (u[k, b] - acc[b]) * q[0, k, b]
                    q[1, k, b] = v
                    nrm[b] += v * v
        _next_rows(u0, qd, nb, ell, acc, nrm, a_prev, bad, lc)
        for k in range(w):
            for b in range(nb):
                q[ell + 1, k, b] *= nrm[b]


@lazy_jit(cache=True, error_model="numpy")
def _run_fit_basis(u, u0, xw, q, qd, nb, p, acc, nrm, a_prev, bad, lc, coef):  # pragma: no cover - compiled
    """:func:`_run_basis` and the coefficients coef (p+1, 3, LANES) = q_l · (x − x_c) of the
    window positions xw (3, 2m+1, LANES) in two passes over the window per degree instead of
    six: the normalisation of q_l, its coefficients and the next b_l = Σ u q_l² in one pass,
    the next polynomial and its squared norm in the other; q (3, 2m+1, LANES) keeps only the
    last three polynomials (slot l mod 3). The same operations on every value (and each sum in
    window order) as :func:`_run_basis` followed by the coefficients' sums: the same bits."""
    w = u.shape[0]
    q0 = _start_rows(w, nb, p, qd, lc)
    for b in range(nb):
        acc[b] = 0.0
        for d in range(3):
            coef[0, d, b] = 0.0
    for k in range(w):
        for b in range(nb):
            q[0, k, b] = q0
            acc[b] += u[k, b] * q0 * q0
            coef[0, 0, b] += q0 * xw[0, k, b]
            coef[0, 1, b] += q0 * xw[1, k, b]
            coef[0, 2, b] += q0 * xw[2, k, b]
    for ell in range(p):
        cur, nxt, prv = ell % 3, (ell + 1) % 3, (ell + 2) % 3
        for b in range(nb):
            nrm[b] = 0.0
        if ell:
            for k in range(w):
                for b in range(nb):
                    v = (u[k, b] - acc[b]) * q[cur, k, b] - a_prev[b] * q[prv, k, b]
                    q[nxt, k, b] = v
                    nrm[b] += v * v
        else:
            for k in range(w):
                for b in range(nb):
                    v = (u[k, b] - acc[b]) * q[0, k, b]
                    q[1, k, b] = v
                    nrm[b] += v * v
        _next_rows(u0, qd, nb, ell, acc, nrm, a_prev, bad, lc)
        e1 = ell + 1
        for b in range(nb):
            acc[b] = 0.0
            for d in range(3):
                coef[e1, d, b] = 0.0
        last = e1 == p  # b_p is not needed
        for k in range(w):
            for b in range(nb):
                qv = q[nxt, k, b] * nrm[b]
                q[nxt, k, b] = qv
                if not last:
                    acc[b] += u[k, b] * qv * qv
                coef[e1, 0, b] += qv * xw[0, k, b]
                coef[e1, 1, b] += qv * xw[1, k, b]
                coef[e1, 2, b] += qv * xw[2, k, b]


@lazy_jit(cache=True, error_model="numpy")
def lane_fits_kernel(t, xt, at, m, p, degs, js, dest, out, rows, bads, mdeg, mj, pa, pb, extra,
                     inc, gram, diff, gain2, xl, xs, xgram, xlc, xse, hinv):  # pragma: no cover - compiled
    """out[dest[k], :, i] (3,) = the order-js[k] derivative (L/s^j) at sample at[i] of the
    degree-degs[k] fit over its standard window (2m+1 samples centred at clip(at[i], m, N − 1 − m)),
    degs[k] ≤ p; xt (3, N) the positions' coordinate rows; NaN where a window has fewer than
    degs[k] + 1 distinct times. Optional outputs, samples last (an empty last axis skips one):

    - ``rows`` (J+1, p+1, b): the scaled basis derivative rows R_{j,l} = q_l^{(j)}(u₀)/h^j (1/s^j);
    - ``bads`` (b,): the lowest degree whose polynomial vanished (> p: none; the moments below
      are not NaN-masked for it);
    - the *moments* of the columns c = (mdeg[c], mj[c]) (degree, order) on these windows:
      ``gram`` (P, b) = ⟨W_a, W_b⟩ = Σ_{l ≤ min(deg_a, deg_b)} R_{j_a,l} R_{j_b,l} for the pairs
      (pa[k], pb[k]) (the basis is orthonormal: no weights); for the columns c = inc[i]
      ``diff`` (I, 3, b) = Σ_{l=deg+1}^{deg+extra} (q_l·(x − x_c)) R_{j,l} (L/s^j) and ``gain2``
      (I, b) = Σ_{l=deg+1}^{deg+extra} R_{j,l}² (1/s^2j): what the degree deg + extra fit on the
      same windows adds (the bias reference, :func:`local_fit.reference_increment`), NaN for a
      column with deg + extra > p;
    - what the Gram matrices of columns on windows of *different* half-widths need
      (:mod:`.local_fit_cross`): for the rows (j_a, p_a, j_b, p_b) of ``xl`` (X, 4), a column
      (p_a, j_a) on these windows against a column (p_b, j_b) on the nested windows of a smaller
      half-width (p_a ≤ p_b + 1), ``xgram`` (X, b) = Σ_{l ≤ min(p_a, p_b + 1)} R_{j_a,l} R_{j_b,l}
      and ``xlc`` (X, b) = R_{j_a,p_a}·lc(q_{p_a}) if p_a = p_b + 1, else 0 (lc the leading
      coefficient in u); for the rows (j, deg) of ``xs`` (S, 2), columns of these windows as the
      smaller side, ``xse`` (S, b) = R_{j,deg+1}/lc(q_{deg+1}) (deg + 1 ≤ p); ``hinv`` (b,) the
      reciprocal half-widths 1/h (1/s).
    """
    w = 2 * m + 1
    jmax = 0
    for j in js:
        jmax = max(jmax, j)
    for j in mj:
        jmax = max(jmax, j)
    if rows.shape[2]:
        jmax = max(jmax, rows.shape[0] - 1)
    for k in range(xl.shape[0]):
        jmax = max(jmax, max(xl[k, 0], xl[k, 2]))
    for k in range(xs.shape[0]):
        jmax = max(jmax, xs[k, 0])
    want_lc = xl.shape[0] > 0 or xs.shape[0] > 0
    lc = np.empty((p + 1 if want_lc else 0, LANES))
    want_inc = diff.shape[2] > 0
    want_x = degs.size > 0 or want_inc
    u = np.empty((w, LANES))
    u0 = np.empty(LANES)
    ih = np.empty(LANES)
    hj = np.empty((jmax + 1, LANES))
    xw = np.empty((3, w, LANES))
    xc = np.empty((3, LANES))
    q = np.empty((3 if want_x else p + 1, w, LANES))  # _run_fit_basis keeps three polynomials
    qd = np.empty((jmax + 1, p + 1, LANES))
    coef = np.empty((p + 1, 3, LANES))
    acc = np.empty(LANES)
    nrm = np.empty(LANES)
    a_prev = np.empty(LANES)
    bad = np.empty(LANES, dtype=np.int64)
    for s in range(0, at.size, LANES):
        nb = min(LANES, at.size - s)
        _run_setup(t, xt, at, s, nb, m, u, u0, ih, xw, xc, bad, want_x)
        if want_x:
            _run_fit_basis(u, u0, xw, q, qd, nb, p, acc, nrm, a_prev, bad, lc, coef)
        else:
            _run_basis(u, u0, q, qd, nb, p, acc, nrm, a_prev, bad, lc)
        for b in range(nb):
            hj[0, b] = 1.0
        for j in range(1, jmax + 1):
            for b in range(nb):
                hj[j, b] = hj[j - 1, b] * ih[b]
        for kk in range(degs.size):
            j = js[kk]
            top = degs[kk]
            for d in range(3):
                for b in range(nb):
                    acc[b] = 0.0
                for ell in range(j, top + 1):  # q_l^{(j)} = 0 for l < j
                    for b in range(nb):
                        acc[b] += qd[j, ell, b] * coef[ell, d, b]
                if j == 0:
                    for b in range(nb):
                        acc[b] += xc[d, b]
                else:
                    for b in range(nb):
                        acc[b] *= hj[j, b]
                for b in range(nb):
                    out[dest[kk], d, s + b] = math.nan if bad[b] <= top else acc[b]
        if rows.shape[2]:
            for j in range(rows.shape[0]):
                for ell in range(p + 1):
                    for b in range(nb):
                        rows[j, ell, s + b] = qd[j, ell, b] * hj[j, b]
        for k2 in range(pa.size):
            ja = mj[pa[k2]]
            jb = mj[pb[k2]]
            for b in range(nb):
                acc[b] = 0.0
            for ell in range(max(ja, jb), min(mdeg[pa[k2]], mdeg[pb[k2]]) + 1):
                for b in range(nb):
                    acc[b] += qd[ja, ell, b] * qd[jb, ell, b]
            for b in range(nb):
                gram[k2, s + b] = acc[b] * (hj[ja, b] * hj[jb, b])
        if want_inc:
            for ci in range(inc.size):
                c = inc[ci]
                j = mj[c]
                lo = mdeg[c] + 1
                hi = mdeg[c] + extra
                if hi > p:
                    for b in range(nb):
                        gain2[ci, s + b] = math.nan
                        for d in range(3):
                            diff[ci, d, s + b] = math.nan
                    continue
                for b in range(nb):
                    acc[b] = 0.0
                for ell in range(lo, hi + 1):
                    for b in range(nb):
                        acc[b] += qd[j, ell, b] * qd[j, ell, b]
                for b in range(nb):
                    gain2[ci, s + b] = acc[b] * (hj[j, b] * hj[j, b])
                for d in range(3):
                    for b in range(nb):
                        acc[b] = 0.0
                    for ell in range(lo, hi + 1):
                        for b in range(nb):
                            acc[b] += qd[j, ell, b] * coef[ell, d, b]
                    for b in range(nb):
                        diff[ci, d, s + b] = acc[b] * hj[j, b]
        if bads.size:
            for b in range(nb):
                bads[s + b] = bad[b]
        for k2 in range(xl.shape[0]):
            ja, pa_, jb, pb_ = xl[k2, 0], xl[k2, 1], xl[k2, 2], xl[k2, 3]
            for b in range(nb):
                acc[b] = 0.0
            for ell in range(max(ja, jb), min(pa_, pb_ + 1) + 1):
                for b in range(nb):
                    acc[b] += qd[ja, ell, b] * qd[jb, ell, b]
            for b in range(nb):
                xgram[k2, s + b] = acc[b] * (hj[ja, b] * hj[jb, b])
            if pa_ == pb_ + 1:
                for b in range(nb):
                    xlc[k2, s + b] = qd[ja, pa_, b] * hj[ja, b] * lc[pa_, b]
            else:
                for b in range(nb):
                    xlc[k2, s + b] = 0.0
        for k2 in range(xs.shape[0]):
            j, dg = xs[k2, 0], xs[k2, 1] + 1
            for b in range(nb):
                xse[k2, s + b] = qd[j, dg, b] * hj[j, b] / lc[dg, b]
        if hinv.size:
            for b in range(nb):
                hinv[s + b] = ih[b]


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
    ih = np.empty(LANES)
    nrm = np.empty(LANES)
    no_x = np.empty((3, 0))
    no_xw = np.empty((3, 0, LANES))
    no_xc = np.empty((3, LANES))
    acc = np.empty(LANES)
    a_prev = np.empty(LANES)
    bad = np.empty(LANES, dtype=np.int64)
    offs = np.empty(LANES, dtype=np.int64)
    no_lc = np.empty((0, LANES))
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
            _run_setup(t, no_x, at, s, nb, m, u, u0, ih, no_xw, no_xc, bad, False)
            _run_basis(u[:w], u0, q, qd, nb, p, acc, nrm, a_prev, bad, no_lc)
            for c in range(ncol):
                if cm[c] != m:
                    continue
                j = cj[c]
                for b in range(nb):
                    i = at[s + b]
                    offs[b] = (min(max(i, m), n - 1 - m) - m) - (min(max(i, mbig), n - 1 - mbig) - mbig)
                    a_prev[b] = ih[b] ** j  # the scale 1/h^j (the norms are no longer needed)
                for ell in range(cp[c] + 1):
                    for b in range(nb):
                        acc[b] = qd[j, ell, b] * a_prev[b]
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
