"""The data part of the measured edge rule (:func:`window_choice._edge_choice`), compiled.

For every candidate edge fit (m, p) and its reference (m_r, p + 2) the squared difference of the
j-th derivative at each of the first ``kmax`` samples, summed over the coordinates (uniform Δt,
per sample spacing: multiply order j by Δt^(−2j)). One pass per half-width m projects each of its
distinct windows onto the orthonormal basis (:mod:`signature.estimation.ortho`) once and
accumulates the fits of every degree as partial sums over the basis terms; the numpy version it
replaces built all seven degrees per sample with masked matrix products and gathered the pairs
with fancy indexing (about 25 ms of a 200-sample ``describe()``; this takes about 1 ms).
"""

from __future__ import annotations

from functools import lru_cache

import numba as nb
import numpy as np
from trajsig.signature.estimation.ortho import MAX_DEGREE, MAX_DERIV, window_basis


@lru_cache(maxsize=64)
def edge_tables(used: tuple[int, ...], kmax: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zero-padded bases of the half-widths ``used`` (M,): ``qs`` (M, 2·max(m)+1, L+1) the
    basis at each window sample, ``rows`` (M, kmax, J+1, L+1) the j-th derivative (÷ m^j) of
    each basis polynomial at the first ``kmax`` samples (the first window's rows for i < m, its
    centre beyond), and ``degs`` (M,) each window's highest degree."""
    n_m = len(used)
    width = 2 * max(used) + 1
    qs = np.zeros((n_m, width, MAX_DEGREE + 1))
    rows = np.zeros((n_m, kmax, MAX_DERIV + 1, MAX_DEGREE + 1))
    degs = np.empty(n_m, dtype=np.int64)
    for s, m in enumerate(used):
        basis = window_basis(m)
        deg = basis.degree
        degs[s] = deg
        qs[s, :2 * m + 1, :deg + 1] = basis.q
        r = min(m, kmax)
        rows[s, :r, :, :deg + 1] = basis.rows[:r]
        rows[s, r:, :, :deg + 1] = basis.centre
        rows[s] /= float(m) ** np.arange(MAX_DERIV + 1)[None, :, None]
    for a in (qs, rows, degs):
        a.setflags(write=False)
    return qs, rows, degs


@nb.njit(cache=True, nogil=True)
def edge_sq(ends: np.ndarray, ms: np.ndarray, degs: np.ndarray, qs: np.ndarray, rows: np.ndarray,
            cand_slot: np.ndarray, cand_p: np.ndarray, ref_slot: np.ndarray,
            kmax: int) -> np.ndarray:  # pragma: no cover - compiled
    """(K, J+1, kmax) Σ_d (D_j(m_k, p_k)(i) − D_j(m_r, p_k + 2)(i))² at the first ``kmax``
    samples of ``ends`` (n, d) per candidate k (slots into ``ms`` for m_k and m_r; NaN where a
    degree exceeds its window's). ``qs``, ``rows``, ``degs``: :func:`edge_tables` of ``ms``."""
    n_m = ms.size
    nd = ends.shape[1]
    nj = rows.shape[2]
    nl = qs.shape[2]
    fits = np.full((n_m, kmax, nj, nl, nd), np.nan)
    for s in range(n_m):
        m = ms[s]
        deg = degs[s]
        nc = max(1, kmax - m)  # distinct windows: rows w .. w+2m for w < nc
        a = np.zeros((nc, deg + 1, nd))
        for w in range(nc):
            for k in range(2 * m + 1):
                for l in range(deg + 1):
                    q = qs[s, k, l]
                    for d in range(nd):
                        a[w, l, d] += q * ends[w + k, d]
        for i in range(kmax):
            w = max(i - m, 0)
            for j in range(nj):
                for d in range(nd):
                    acc = 0.0
                    for l in range(deg + 1):
                        acc += rows[s, i, j, l] * a[w, l, d]
                        fits[s, i, j, l, d] = acc
    nk = cand_slot.size
    sq = np.empty((nk, nj, kmax))
    for c in range(nk):
        s1 = cand_slot[c]
        s2 = ref_slot[c]
        p = cand_p[c]
        if p + 2 >= nl:
            sq[c] = np.nan
            continue
        for j in range(nj):
            for i in range(kmax):
                acc = 0.0
                for d in range(nd):
                    v = fits[s1, i, j, p, d] - fits[s2, i, j, p + 2, d]
                    acc += v * v
                sq[c, j, i] = acc
    return sq
