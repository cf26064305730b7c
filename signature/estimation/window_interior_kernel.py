"""Compiled interior bias measurement of the window rule (:func:`window_interior._interior_sq`,
uniform timestamps): every candidate's window statistics in one call per pass.

The numpy measurement projects the windows onto ~220 zero-padded basis columns in one matrix
product (about twice the multiply-adds that the columns' own 2m+1 taps need), then reads the mean
squares and neighbouring products of the coefficients by further passes, and filters the few
candidates whose reference is wider (m_ref > m) one by one. This kernel takes the same quantities
in one pass: per centre and column it forms the symmetric and antisymmetric sums x(c+k) ± x(c−k)
once (a basis polynomial of even degree is even, of odd degree odd, so a coefficient needs only
the m + 1 taps of one side), projects them onto each column's own taps, and sums the squares and
products as it goes; the direct candidates' fits are filtered from the same windows. The first
pass keeps the coefficients (in per-thread work arrays reused across calls, :mod:`.work_arrays`:
no fresh pages per call) for the second pass, which projects them on the binormal.

The values agree with the numpy measurement to rounding (other summation orders, the basis's one
side for both); :func:`window_choice.choose_windows` measures again in numpy wherever that
rounding could change a window choice (:func:`window_interior.rounding_could_flip`, which checks
the reachable pairs with :func:`ortho.near_tie_within`). Whether a call runs here is
:mod:`.short_path`'s rule.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.ortho import window_basis
from trajsig.signature.estimation.polyfit import MAX_DERIV, uniform_weights
from trajsig.signature.estimation.work_arrays import work_array
from trajsig.signature.lazy_jit import lazy_jit


@lru_cache(maxsize=64)
def kernel_tables(terms: tuple[tuple[int, int], ...], direct: tuple[tuple[int, int, int], ...]
                  ) -> tuple[np.ndarray, ...]:
    """Data-independent inputs of :func:`interior_stats_kernel`: ``term_m`` (S,) each column's
    half-width, ``q`` its basis taps at offsets 0..m (one side; flattened, from ``q_at`` (S+1,)),
    ``parity`` (S,) its degree's parity; ``filt`` (D, 2, J+1, 2r+1) the direct candidates' centred
    fit and reference filters per unit half-width (order j ÷ m^j), centred in the widest
    reference (r = its half-width). Cached; read-only."""
    term_m = np.array([m for m, _ in terms], dtype=np.int64)
    parity = np.array([ell % 2 for _, ell in terms], dtype=np.int64)
    parts = [window_basis(m).q[m:, ell] for m, ell in terms]
    q_at = np.concatenate([[0], np.cumsum([p.size for p in parts])]).astype(np.int64)
    q = np.concatenate(parts) if parts else np.zeros(0)
    r = max((mr for _, _, mr in direct), default=0)
    filt = np.zeros((len(direct), 2, MAX_DERIV + 1, 2 * r + 1))
    per = np.arange(MAX_DERIV + 1)[:, None]
    for i, (m, p, mr) in enumerate(direct):
        filt[i, 0, :, r - m:r + m + 1] = uniform_weights(m, p, MAX_DERIV)[m] / float(m) ** per
        filt[i, 1, :, r - mr:r + mr + 1] = uniform_weights(mr, p + 2, MAX_DERIV)[mr] / float(mr) ** per
    out = (term_m, q, q_at, parity, filt)
    for a in out:
        a.setflags(write=False)
    return out


@lazy_jit(cache=True, error_model="numpy")
def interior_stats_kernel(win, big, term_m, q, q_at, parity, filt, per_dt, sym, coef, sums, dfit,
                          dsq):  # pragma: no cover - compiled
    """First pass. ``win`` (2·big+1, n) the window samples (:func:`ortho.windows`, n = c·d);
    writes ``coef`` (S, n) each column's orthonormal coefficients, ``sums`` (2, S) their sums of
    squares and of products with the next column (0 for the last), ``dfit`` (D, J+1, n) the
    direct candidates' differences fit − reference (order j times ``per_dt[j]`` = Δt^−j) and
    ``dsq`` (D, J+1) their sums of squares. ``sym`` (2, big+1, n) is work space."""
    n = win.shape[1]
    nterm = term_m.size
    mmax = 0
    for s in range(nterm):
        mmax = max(mmax, term_m[s])
    for i in range(n):
        sym[0, 0, i] = win[big, i]
        sym[1, 0, i] = 0.0
    for k in range(1, mmax + 1):  # x(c + k) ± x(c − k), shared by every column
        up = win[big + k]
        dn = win[big - k]
        for i in range(n):
            sym[0, k, i] = up[i] + dn[i]
            sym[1, k, i] = up[i] - dn[i]
    for s in range(nterm):
        m = term_m[s]
        taps = q[q_at[s]:q_at[s + 1]]
        dst = coef[s]
        if parity[s] == 0:
            w0 = taps[0]
            src = sym[0, 0]
            for i in range(n):
                dst[i] = w0 * src[i]
        else:
            for i in range(n):
                dst[i] = 0.0
        side = sym[parity[s]]
        for k in range(1, m + 1):
            w = taps[k]
            src = side[k]
            for i in range(n):
                dst[i] += w * src[i]
    for s in range(nterm):
        sums[0, s] = _dot(coef[s], coef[s])
        sums[1, s] = _dot(coef[s], coef[s + 1]) if s + 1 < nterm else 0.0
    nd = filt.shape[0]
    if nd == 0:
        return
    r = (filt.shape[3] - 1) // 2
    acc = np.empty(n)
    for c in range(nd):
        for j in range(filt.shape[2]):
            out = dfit[c, j]
            for i in range(n):
                out[i] = 0.0
            for side in range(2):
                for i in range(n):
                    acc[i] = 0.0
                for k in range(2 * r + 1):
                    w = filt[c, side, j, k]
                    if w != 0.0:
                        src = win[big - r + k]
                        for i in range(n):
                            acc[i] += w * src[i]
                sc = per_dt[j] if side == 0 else -per_dt[j]
                for i in range(n):
                    out[i] += sc * acc[i]
            dsq[c, j] = _dot(out, out)


@lazy_jit(cache=True, error_model="numpy")
def interior_stats_bn_kernel(coef, bn, dfit, sums, dsq):  # pragma: no cover - compiled
    """Second pass: as :func:`interior_stats_kernel`'s ``sums`` and ``dsq``, of the stored
    ``coef`` (S, c·d) and ``dfit`` (D, J+1, c·d) projected on the unit binormals ``bn`` (c, d)."""
    c_n = bn.shape[0]
    nterm = coef.shape[0]
    proj = np.empty((2, c_n))
    if nterm:
        _project(coef[0], bn, proj[0])
    for s in range(nterm):  # proj[s % 2] holds column s, projected
        cur = proj[s % 2]
        sums[0, s] = _dot(cur, cur)
        if s + 1 < nterm:
            nxt = proj[(s + 1) % 2]
            _project(coef[s + 1], bn, nxt)
            sums[1, s] = _dot(cur, nxt)
        else:
            sums[1, s] = 0.0
    for c in range(dfit.shape[0]):
        for j in range(dfit.shape[1]):
            _project(dfit[c, j], bn, proj[0])
            dsq[c, j] = _dot(proj[0], proj[0])


@lazy_jit(cache=True, error_model="numpy")
def _project(row, bn, out):  # pragma: no cover - compiled
    """``out`` (c,) = Σ_d row[c·d + e]·bn[c, e]: a centre-major (c·d,) row on the binormals."""
    c_n, d = bn.shape
    for c in range(c_n):
        acc = 0.0
        for e in range(d):
            acc += row[c * d + e] * bn[c, e]
        out[c] = acc


@lazy_jit(cache=True, error_model="numpy")
def _dot(a, b):  # pragma: no cover - compiled
    """Σ a·b over a 1-D run, in four interleaved partial sums (they pipeline)."""
    n = a.size
    s0 = s1 = s2 = s3 = 0.0
    i = 0
    while i + 4 <= n:
        s0 += a[i] * b[i]
        s1 += a[i + 1] * b[i + 1]
        s2 += a[i + 2] * b[i + 2]
        s3 += a[i + 3] * b[i + 3]
        i += 4
    while i < n:
        s0 += a[i] * b[i]
        i += 1
    return (s0 + s1) + (s2 + s3)


ROUNDING_SLACK = 2e-11
"""Extra width (in log) that :func:`rounding_flip_kernel` adds to every pair's test: the numpy
check (:func:`ortho.near_tie_within`) compares logarithms offset by 4096 per column (|key| up to
~2·10⁴, ulp 3.6e-12), so its differences carry up to ~6e-12 of rounding that the kernel's unshifted
ones do not; with this slack the kernel says True wherever the numpy check does."""


@lazy_jit(cache=True, error_model="numpy")
def rounding_flip_kernel(sq, rounding, col0, pa, s0, s1, nscores, far, reach_factor, log_tie, margin
                         ):  # pragma: no cover - compiled
    """:func:`window_interior.rounding_could_flip` in one compiled pass: ``sq`` (K, J') the squared
    differences, ``rounding`` (K, J+1) the tables' rounding units (columns ``col0``..), ``pa``
    (J',) Δt^−j·amplitude, ``s0``, ``s1`` (K, J') the scores (``nscores`` of them used), ``far``
    :data:`~window_interior.FAR_RTOL`, ``reach_factor`` 1 + 10·far, ``log_tie`` log(1 − TIE_RTOL),
    ``margin`` the tie margin. The same relative roundings (the same operations), the same
    reachable values; each pair of one column tested on its own logarithms with
    :data:`ROUNDING_SLACK` more width than the numpy check (so True wherever it is)."""
    k_n, j_n = sq.shape
    rel = np.empty((k_n, j_n))
    for i in range(k_n):
        for j in range(j_n):
            x = sq[i, j]
            r = 0.0
            if np.isfinite(x):
                d = rounding[i, col0 + j] * pa[j]
                r = (2.0 * np.sqrt(x) * d + d * d) / s0[i, j]
            if not r <= far:
                return True
            rel[i, j] = r
    at = np.empty(k_n, dtype=np.int64)
    logs = np.empty(k_n)
    width = np.empty(k_n)
    for sc in range(nscores):
        v = s0 if sc == 0 else s1
        for j in range(j_n):
            run = np.inf
            cnt = 0
            for i in range(k_n):
                x = v[i, j]
                f = np.inf if np.isnan(x) else x
                if f <= run * reach_factor and np.isfinite(x) and x > 0.0:
                    at[cnt] = i
                    logs[cnt] = np.log(x)
                    r = rel[i, j]
                    width[cnt] = -np.log1p(-min(r, 0.5)) if r < 0.5 else np.inf
                    cnt += 1
                run = min(run, f)
            for a in range(cnt):
                target = logs[a] + log_tie
                for b in range(cnt):
                    if b != a and abs(logs[b] - target) <= width[a] + width[b] + margin + ROUNDING_SLACK:
                        return True
    return False


INTERIOR_KERNELS = (interior_stats_kernel, interior_stats_bn_kernel, _project, _dot, rounding_flip_kernel)
"""The compiled kernels of the interior measurement (:mod:`.short_path` prices their load)."""


def interior_stats_compiled(win: np.ndarray, tables: dict, c: int, dt: float, bn: np.ndarray | None,
                            coefs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean squares (S,), mean products with the next column (S,), direct candidates' mean
    squared differences (D, J+1)) of :func:`window_interior._interior_sq` by the compiled kernels:
    the first call of a choice (``bn`` None) measures and keeps its coefficients in ``coefs``,
    a call with binormals ``bn`` (c, 3) projects the kept ones."""
    if "kernel" not in coefs:
        big = (win.shape[0] - 1) // 2
        term_m, q, q_at, parity, filt = kernel_tables(tables["terms"], tables["direct"])
        n = win.shape[1]
        nterm, nd = term_m.size, filt.shape[0]
        coef = work_array("interior_coef", (nterm, n))
        dfit = work_array("interior_dfit", (nd, MAX_DERIV + 1, n))
        sym = work_array("interior_sym", (2, big + 1, n))
        sums = np.empty((2, nterm))
        dsq = np.empty((nd, MAX_DERIV + 1))
        per_dt = dt ** -np.arange(MAX_DERIV + 1, dtype=np.float64)
        interior_stats_kernel.compiled()(np.ascontiguousarray(win), big, term_m, q, q_at, parity, filt,
                                         per_dt, sym, coef, sums, dfit, dsq)
        coefs["kernel"] = (coef, dfit)
    else:
        coef, dfit = coefs["kernel"]
        sums = np.empty((2, coef.shape[0]))
        dsq = np.empty((dfit.shape[0], MAX_DERIV + 1))
        if bn is None:
            raise ValueError("the first pass of a window choice is measured only once")
    if bn is not None:
        interior_stats_bn_kernel.compiled()(coef, np.ascontiguousarray(bn), dfit, sums, dsq)
    return sums[0] / c, sums[1] / c, dsq / c
