"""Gram matrices ⟨W_a, W_b⟩ of the non-uniform fit columns, without weight rows where two columns
share a window.

A column (m, p, j[, m_e, p_e]) of :func:`signature.estimation.polyfit.fit_columns` at sample i
is the order-j derivative of the degree-p fit over the standard window of half-width m (centred
at clip(i, m, N − 1 − m)), or of its edge fit (m_e, p_e) at the first and last m samples. Two
columns whose fits at sample i have the same half-width share that window and its orthonormal
basis q_0, q_1, … (nested in the degree), so with the scaled derivative rows
R_{j,l} = q_l^{(j)}(u₀)/h^j (:func:`local_fit.derivative_rows`) their weights are
W = Σ_{l ≤ p} R_{j,l} q_l and ⟨W_a, W_b⟩ = Σ_{l ≤ min(p_a, p_b)} R_{j_a,l} R_{j_b,l}: a sum of
min(p_a, p_b) + 1 products instead of one over 2m+1 weights that had to be built first. Only
pairs on different windows take the weights themselves
(:func:`signature.estimation.linear_weights.column_weights`, :func:`weights_gram`; compiled
above the kernels' size, :func:`~.local_fit_lanes.lane_gram_kernel`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from trajsig.signature.estimation import local_fit_lanes as lanes
from trajsig.signature.estimation.linear_weights import column_weights
from trajsig.signature.estimation.local_fit import _rows_of, derivative_rows, gram_of
from trajsig.signature.estimation.local_fit_cross import cross_gram
from trajsig.signature.estimation.local_fit_kernels import runs_compiled
from trajsig.signature.estimation.polyfit import Spec, _edge_of


def _effective_fits(specs: Sequence[Spec], at: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(K, b) half-widths and degrees of the fit each column uses at the samples ``at``: its main
    fit, or its edge fit at the first and last m samples."""
    ms = np.empty((len(specs), at.size), dtype=np.int64)
    ps = np.empty_like(ms)
    for k, spec in enumerate(specs):
        m, p = int(spec[0]), int(spec[1])
        me, pe = _edge_of(spec)
        edge = (at < m) | (at > n - 1 - m)
        ms[k] = np.where(edge, me, m)
        ps[k] = np.where(edge, pe, p)
    return ms, ps


def gram_at(t: np.ndarray, specs: Sequence[Spec], at: np.ndarray) -> np.ndarray:
    """(K, K, b) Gram matrices ⟨W_a, W_b⟩ (1/s^(j_a + j_b)) of the weights of the columns
    ``specs`` at the samples ``at`` on non-uniform times ``t`` (N,): the same values, to
    rounding, as the Gram matrices of :func:`~signature.estimation.linear_weights.column_weights`
    (module docstring; NaN where a window is singular). A column repeated in ``specs`` is
    computed once. Below the compiled kernels' size (:func:`local_fit_kernels.runs_compiled`) the
    weights' own Gram matrices (the numpy fits keep those weights in a describe scope)."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    at = np.ascontiguousarray(at, dtype=np.int64)
    specs = [tuple(int(v) for v in s) for s in specs]
    n = t.shape[0]
    big = max(int(s[0]) for s in specs)
    if len({s[0] for s in specs}) == 1 and all(_edge_of(s) == (s[0], s[1]) and s[2] for s in specs):
        # one window for every column: every entry from the fit pass's moments in one gather
        # (the compiled pass's, or the numpy fit's of one degree, local_fit._numpy_moments)
        cols = [(s[1], s[2]) for s in specs]
        got = gram_of(t, at, big, [(a, b) for a in cols for b in cols], max(s[1] for s in specs))
        if got is not None:
            return got.reshape(len(specs), len(specs), at.size)
    if not runs_compiled(at.size, big, max(int(s[1]) for s in specs)):
        # the numpy fits keep their weights in the describe scope (weight_store): read them back
        return weights_gram(column_weights(t, specs, at)[1], specs)
    gram = np.empty((len(specs), len(specs), at.size))
    if all(_edge_of(s) == (s[0], s[1]) for s in specs):  # no edge fits: one group, every sample
        _group_gram(t, specs, at, np.array([s[0] for s in specs]), np.array([s[1] for s in specs]), gram)
        return gram
    ms, ps = _effective_fits(specs, at, n)
    inner = (at >= big) & (at <= n - 1 - big)  # every column on its main fit
    groups = [(np.flatnonzero(inner), [int(s[0]) for s in specs], [int(s[1]) for s in specs])]
    rest = np.flatnonzero(~inner)
    if rest.size:  # a few groups of samples at the ends, each column on the same fit within one
        keys, inverse = np.unique(np.concatenate([ms[:, rest], ps[:, rest]]).T, axis=0, return_inverse=True)
        groups += [(rest[inverse.ravel() == g], key[:len(specs)], key[len(specs):])
                   for g, key in enumerate(keys)]
    for sel, gm, gp in groups:
        if not sel.size:
            continue
        view = sel.size == sel[-1] - sel[0] + 1  # consecutive: write into a view of ``gram``
        part = slice(int(sel[0]), int(sel[-1]) + 1) if view else sel
        out = gram[:, :, part] if view else np.empty((len(specs), len(specs), sel.size))
        _group_gram(t, specs, at[part], np.asarray(gm), np.asarray(gp), out)
        if not view:
            gram[:, :, part] = out
    return gram


def weights_gram(w: np.ndarray, specs: Sequence[Spec]) -> np.ndarray:
    """(K, K, b) Gram matrices ⟨W_a, W_b⟩ (the samples last) of the weights ``w`` (b, K, L) of
    the columns ``specs``: one dot product per pair of distinct columns over the transposed
    weights (a column repeated in ``specs``, e.g. r‴ for κ_s and τ, is computed once)."""
    keys = [tuple(int(v) for v in s) for s in specs]
    first = [keys.index(k) for k in keys]  # the first column of each distinct spec
    wt = np.ascontiguousarray(w.transpose(1, 2, 0))  # (K, L, b): every product on contiguous rows
    gram = np.empty((len(keys), len(keys), w.shape[0]))
    done: dict[tuple[int, int], np.ndarray] = {}
    for a in range(len(keys)):
        for b in range(a, len(keys)):
            key = (min(first[a], first[b]), max(first[a], first[b]))
            if key not in done:
                done[key] = np.einsum("lb,lb->b", wt[key[0]], wt[key[1]], out=gram[a, b])
            else:
                gram[a, b] = done[key]
            gram[b, a] = gram[a, b]
    return gram


def _group_gram(t: np.ndarray, specs: list[tuple[int, ...]], at: np.ndarray, ms: np.ndarray,
                ps: np.ndarray, out: np.ndarray) -> None:
    """:func:`gram_at` into ``out`` (K, K, b) for samples whose columns all use the fits
    (ms[k], ps[k]): same-window pairs from the derivative rows, the others from the weights."""
    js = [spec[2] for spec in specs]
    first = [specs.index(s) for s in specs]  # the first column of each distinct spec
    pairs = sorted({(min(first[a], first[b]), max(first[a], first[b]))
                    for a in range(len(specs)) for b in range(a, len(specs))})
    same = [(a, b) for a, b in pairs if ms[a] == ms[b]]
    cross = [(a, b) for a, b in pairs if ms[a] != ms[b]]
    done: dict[tuple[int, int], np.ndarray] = {}
    top_p = {int(m): int(ps[ms == m].max()) for m in {ms[a] for a, _ in same}}
    for m in top_p:  # pairs whose Gram the fit pass kept (its moments): one gather per half-width
        on_m = [(a, b) for a, b in same if ms[a] == m and js[a] and js[b]]
        got = gram_of(t, at, m, [((int(ps[a]), js[a]), (int(ps[b]), js[b])) for a, b in on_m], top_p[m])
        if got is not None:
            for (a, b), g in zip(on_m, got, strict=True):
                out[a, b] = g
                done[(a, b)] = out[a, b]
    rows: dict[int, np.ndarray] = {}
    for a, b in same:
        if (a, b) in done:
            continue
        m = int(ms[a])
        if m not in rows:
            rows[m] = derivative_rows(t, at, m, top_p[m])
        r = rows[m]
        top = int(min(ps[a], ps[b])) + 1
        done[(a, b)] = np.einsum("lb,lb->b", r[js[a], :top], r[js[b], :top], out=out[a, b])
    if cross:
        keys = []
        for a, b in cross:  # (larger window's column, smaller window's column)
            big, small = (a, b) if ms[a] > ms[b] else (b, a)
            keys.append((int(ms[big]), int(ps[big]), js[big], int(ms[small]), int(ps[small]), js[small]))
        compiled = runs_compiled(at.size, int(ms.max()), int(ps.max()))
        got = cross_gram(t, _rows_of(at), keys) if compiled else None
        if got is not None:  # from the fit passes' cross-window moments
            for (a, b), g in zip(cross, got, strict=True):
                out[a, b] = g
                done[(a, b)] = out[a, b]
            cross = []
    if cross:
        cols = sorted({k for pair in cross for k in pair})
        if runs_compiled(at.size, int(ms.max()), int(ps.max())):
            res = np.empty((len(cross), at.size))
            lanes.lane_gram_kernel.compiled()(
                t, at, ms[cols].astype(np.int64), ps[cols].astype(np.int64),
                np.array([js[k] for k in cols], dtype=np.int64),
                np.array([cols.index(a) for a, _ in cross], dtype=np.int64),
                np.array([cols.index(b) for _, b in cross], dtype=np.int64), res)
            for (a, b), g in zip(cross, res, strict=True):
                out[a, b] = g
                done[(a, b)] = out[a, b]
        else:  # from their weights
            sub = [specs[k] for k in cols]
            g = weights_gram(column_weights(t, sub, at)[1], sub)
            for a, b in cross:
                out[a, b] = g[cols.index(a), cols.index(b)]
                done[(a, b)] = out[a, b]
    for a in range(len(specs)):
        for b in range(a, len(specs)):
            out[a, b] = done[(min(first[a], first[b]), max(first[a], first[b]))]
            out[b, a] = out[a, b]
