"""The linear weights of the local polynomial fits: each derivative estimate of
:func:`signature.estimation.polyfit.fit_columns` is Σ_l W[i, k, l] x_l, the same weights for x, y
and z (:func:`column_weights`); the standard errors' Gram matrices and bias differences are
built from them. Units 1/s^j for the j-th derivative.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.polynomial import legendre as L
from trajsig.signature.estimation.local_fit import fit_weights
from trajsig.signature.estimation.polyfit import Spec, _edge_of, is_uniform, span, uniform_column_weights


def fit_weights_at(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                   j: int) -> np.ndarray:
    """(b, 2m+1) weights of the j-th derivative at samples ``at`` of the degree-p LS fits over the
    windows of 2m+1 samples centred at ``centres`` (the linear map of
    :func:`signature.estimation.polyfit.fit_at`), in 1/s^j. Batched over the samples
    (:func:`signature.estimation.local_fit.fit_weights`); the
    :func:`fit_weights_at_reference` gives the same to rounding."""
    return fit_weights(np.ascontiguousarray(t, dtype=np.float64),
                       np.ascontiguousarray(centres, dtype=np.int64),
                       np.ascontiguousarray(at, dtype=np.int64), int(m), int(p), (int(j),))[:, 0]


def fit_weights_at_reference(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                             j: int) -> np.ndarray:
    """:func:`fit_weights_at` with batched numpy normal equations (the tests' reference)."""
    w = 2 * m + 1
    tw = sliding_window_view(t, w)[centres - m]
    tc = t[centres]
    h = np.maximum(tw[:, -1] - tc, tc - tw[:, 0])
    u = (tw - tc[:, None]) / h[:, None]
    u0 = (t[at] - tc) / h
    phi = L.legvander(u, p)  # (b, w, p+1)
    phit = phi.transpose(0, 2, 1)
    gram = phit @ phi  # batched matmul (einsum here has no BLAS path)
    dj = np.stack([L.legval(u0, L.legder(np.eye(p + 1)[ell], j)) if ell >= j else np.zeros_like(u0)
                   for ell in range(p + 1)], axis=1)  # (b, p+1)
    # weights dⱼᵀ G⁻¹ Φᵀ = (G⁻¹ dⱼ)ᵀ Φᵀ (G symmetric): one right-hand side per sample, not 2m+1
    y = np.linalg.solve(gram, dj[:, :, None])[:, :, 0]  # (b, p+1)
    return (phi @ y[:, :, None])[:, :, 0] / h[:, None] ** j


def column_weights(t: np.ndarray, specs: Sequence[Spec], at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The linear weights of :func:`~signature.estimation.polyfit.fit_columns`.

    Args:
        t: (N,) strictly increasing times, s.
        specs: K column specs (:data:`~signature.estimation.polyfit.Spec`).
        at: (b,) sample indices.

    Returns:
        start (b,) int and W (b, K, 2R+1) (R = :func:`span`): ``fit_columns(t, x, specs)[at[i], k]``
        equals ``W[i, k] @ x[start[i]:start[i] + 2R + 1]`` (positions relative to any origin for
        derivative orders ≥ 1). Units 1/s^j. Uniform times:
        :func:`~signature.estimation.polyfit.uniform_column_weights`.
    """
    t = np.asarray(t, dtype=np.float64)
    at = np.asarray(at, dtype=np.int64)
    specs = tuple(tuple(int(v) for v in s) for s in specs)
    n = t.shape[0]
    big = span(specs)
    width = 2 * big + 1
    start = np.clip(at - big, 0, n - width)
    if is_uniform(t):
        return start, uniform_column_weights(specs, n, (t[-1] - t[0]) / (n - 1), at)
    out = None  # allocated only when the columns are assembled (not when one fit's rows are W)
    rows = np.arange(at.size)
    lo, hi = at, n - 1 - at
    groups: dict[tuple[int, int, int, int], list[int]] = {}  # one factorisation per fit pair
    for k, spec in enumerate(specs):
        groups.setdefault((spec[0], spec[1], *_edge_of(spec)), []).append(k)
    for (m, p, me, pe), ks in groups.items():
        js = tuple(specs[k][2] for k in ks)
        edge = (lo < m) | (hi < m)
        for mask, mm, pp in ((~edge, m, p), (edge, me, pe)) if (me, pe) != (m, p) else \
                ((np.ones(at.size, bool), m, p),):
            if not mask.any():
                continue
            sel = at[mask]
            centres = np.clip(sel, mm, n - 1 - mm)
            wrows = fit_weights(t, centres, sel, mm, pp, js)  # (b, len(js), 2mm+1)
            off = centres - mm - start[mask]
            if len(groups) == 1 and mask.all() and width == 2 * mm + 1 and not off.any():
                return start, wrows  # one fit for every column (ks = 0..K−1), one window: W itself
            dest = rows[mask]
            if out is None:
                out = np.zeros((at.size, len(specs), width))
            for o in np.unique(off).tolist():  # a few offsets (0 in the interior): slices
                same = off == o
                cols = slice(o, o + 2 * mm + 1)
                if same.all() and mask.all():
                    out[:, ks, cols] = wrows
                else:
                    out[dest[same][:, None], np.asarray(ks)[None, :], cols] = wrows[same]
    return start, np.zeros((at.size, len(specs), width)) if out is None else out
