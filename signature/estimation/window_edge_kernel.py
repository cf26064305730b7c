"""Compiled measured-edge table (:func:`window_edge.edge_sq_table`, uniform timestamps) in one call.

The numpy table takes ~50 small products and slices per call (~3 ms at 200 samples, mostly
per-call overhead: its arithmetic is ~0.3 ms of BLAS). This kernel computes the same table in
one compiled pass, with less arithmetic: per half-width m the window's orthonormal coefficients
a_l (l ≤ L = min(10, 2m)) at the first window and at every window centred at the first kmax
samples, then the fits of all degrees p = 4..10 as running sums Σ_{l≤p} r_l a_l of the basis
derivative rows r (:func:`ortho.window_basis`; the centre rows of the other parity are exact
zeros and skipped), then per candidate the squared differences from its reference fit. The
inner loops run over contiguous (window, column) runs, so they vectorise without reassociating
a sum (no ``fastmath``). The values agree with the numpy table to rounding (the two sum the same
terms in another order); the choices they feed are identical on the tested cases
(tests/signature/test_edge_kernel.py). Whether a call runs here is :mod:`.short_path`'s rule.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.ortho import MAX_DEGREE, window_basis
from trajsig.signature.estimation.polyfit import MAX_DERIV
from trajsig.signature.lazy_jit import lazy_jit

NDEG = MAX_DEGREE - MAX_DERIV + 1
"""Degrees 4..10 of the edge-fit tables (index 0 is degree 4 = MAX_DERIV)."""


@lru_cache(maxsize=256)
def kernel_tables(used: tuple[int, ...], kmax: int, orders: tuple[int, ...]
                  ) -> tuple[np.ndarray, ...]:
    """Data-independent inputs of :func:`edge_sq_kernel` for the half-widths ``used``, the first
    ``kmax`` samples and derivative ``orders`` (J'), flattened per half-width: ``q`` the bases
    (2m+1, L+1) row-major one after another from ``q_at``; ``shifted`` (r, J', L+1) the basis
    derivative rows at the samples i < r = min(m, kmax) ÷ m^j, from ``s_at``; ``centre`` (U, J',
    L_max+1) the centre rows ÷ m^j; ``deg`` (U,) L. Cached; read-only."""
    js = np.array(orders)
    q_parts, s_parts, q_at, s_at = [], [], [0], [0]
    centre = np.zeros((len(used), len(orders), MAX_DEGREE + 1))
    deg = np.empty(len(used), dtype=np.int64)
    for u, m in enumerate(used):
        basis = window_basis(m)
        per_m = float(m) ** js[:, None]
        r = min(m, kmax)
        q_parts.append(basis.q.ravel())
        s_parts.append((basis.rows[:r, js] / per_m).ravel())
        q_at.append(q_at[-1] + basis.q.size)
        s_at.append(s_at[-1] + s_parts[-1].size)
        centre[u, :, :basis.degree + 1] = basis.centre[js] / per_m
        deg[u] = basis.degree
    out = (np.concatenate(q_parts), np.array(q_at, dtype=np.int64), np.concatenate(s_parts),
           np.array(s_at, dtype=np.int64), centre, deg)
    for a in out:
        a.setflags(write=False)
    return out


@lazy_jit(cache=True, error_model="numpy")
def _fits_of_half_width(ends, m, kmax, q, shifted, centre, deg, fits):  # pragma: no cover - compiled
    """Write into ``fits`` (7, J', kmax, d) the fits of degrees 4..10 (NaN above ``deg``) of
    half-width ``m`` at the first ``kmax`` samples of ``ends`` (rows, d) row-major: the first
    window's coefficients for i < m, the window centred at i beyond."""
    d = ends.shape[1]
    nj = centre.shape[0]
    nl = deg + 1
    r = min(m, kmax)
    nc = max(kmax - m, 1)  # windows centred at m..kmax-1 (at least the first one, centred at m)
    n = nc * d
    flat = ends.ravel()
    coef = np.zeros((nl, n))  # coef[l, (c − m)·d + col]: the window centred at c
    for ell in range(nl):  # contiguous slices in the inner loops: they vectorise
        dst = coef[ell]
        for k in range(2 * m + 1):
            w = q[k * nl + ell]
            src = flat[k * d:k * d + n]
            for s in range(n):
                dst[s] += w * src[s]
    for i in range(r):  # i < r: the first window's polynomial at sample i
        for jj in range(nj):
            rows = shifted[(i * nj + jj) * nl:(i * nj + jj + 1) * nl]
            for col in range(d):
                acc = 0.0
                for ell in range(nl):
                    acc += rows[ell] * coef[ell, col]
                    if ell >= MAX_DERIV:
                        fits[ell - MAX_DERIV, jj, i, col] = acc
                for p in range(nl, MAX_DEGREE + 1):
                    fits[p - MAX_DERIV, jj, i, col] = np.nan
    ncent = (kmax - r) * d  # i ≥ r = m: the window centred at i, coefficient block i − m
    acc = np.empty(ncent)
    for jj in range(nj):
        acc[:] = 0.0
        for ell in range(nl):
            g = centre[jj, ell]
            if g != 0.0:  # the centre rows of the other parity are exact zeros
                src = coef[ell]
                for s in range(ncent):
                    acc[s] += g * src[s]
            if ell >= MAX_DERIV:
                dst = fits[ell - MAX_DERIV, jj].ravel()[r * d:kmax * d]
                for s in range(ncent):
                    dst[s] = acc[s]
        for p in range(nl, MAX_DEGREE + 1):
            dst = fits[p - MAX_DERIV, jj].ravel()[r * d:kmax * d]
            for s in range(ncent):
                dst[s] = np.nan


@lazy_jit(cache=True, error_model="numpy")
def edge_sq_kernel(ends, kmax, used, q, q_at, shifted, s_at, centre, deg, slot_e, slot_r, pe,
                   sq):  # pragma: no cover - compiled
    """``sq`` (K, J', kmax): Σ over the d columns of ``ends`` of (edge fit − reference fit)² of
    each candidate (half-width slots ``slot_e``/``slot_r`` into ``used``, degree ``pe`` and
    pe + 2) at the first ``kmax`` samples; NaN where a degree exceeds its window's or pe + 2 > 10."""
    nj = centre.shape[1]
    d = ends.shape[1]
    fits = np.empty((used.size, NDEG, nj, kmax, d))
    for u in range(used.size):
        _fits_of_half_width(ends, used[u], kmax, q[q_at[u]:q_at[u + 1]],
                            shifted[s_at[u]:s_at[u + 1]], centre[u], deg[u], fits[u])
    diff = np.empty((kmax, d))
    for k in range(pe.size):
        p = pe[k] - MAX_DERIV
        for jj in range(nj):
            if p + 2 >= NDEG:
                sq[k, jj, :] = np.nan
                continue
            fe = fits[slot_e[k], p, jj]
            fr = fits[slot_r[k], p + 2, jj]
            for i in range(kmax):
                for col in range(d):
                    diff[i, col] = fe[i, col] - fr[i, col]
            for i in range(kmax):
                acc = 0.0
                for col in range(d):
                    acc += diff[i, col] * diff[i, col]
                sq[k, jj, i] = acc


EDGE_KERNELS = (edge_sq_kernel, _fits_of_half_width)
"""The compiled kernels of the measured edge table (:mod:`.short_path` prices their load)."""


def edge_sq_compiled(ends: np.ndarray, tab: dict[str, np.ndarray], kmax: int,
                     orders: tuple[int, ...]) -> np.ndarray:
    """:func:`window_edge.edge_sq_table` by :func:`edge_sq_kernel` (compiled on first use): (K,
    J', kmax) squared edge-fit differences of the candidates of ``tab`` at the first ``kmax``
    samples of ``ends`` (n, d), per sample spacing."""
    used = np.unique(np.concatenate([tab["m"], tab["mr"]]))
    q, q_at, shifted, s_at, centre, deg = kernel_tables(tuple(int(m) for m in used), kmax, tuple(orders))
    rows = max(kmax + int(used[-1]), 2 * int(used[-1]) + 1)
    src = np.zeros((rows, ends.shape[1]))  # rows past the end only meet zero filter taps
    src[:min(ends.shape[0], rows)] = ends[:rows]
    sq = np.empty((tab["m"].size, len(orders), kmax))
    edge_sq_kernel.compiled()(src, kmax, used.astype(np.int64), q, q_at, shifted, s_at, centre, deg,
                              np.searchsorted(used, tab["m"]), np.searchsorted(used, tab["mr"]),
                              np.array(tab["p"], dtype=np.int64), sq)  # writable: one signature
    return sq
