"""Per-sample standard errors of the polyfit invariants (first-order / delta method).

Every derivative estimate of :func:`signature.estimation.polyfit.fit_columns` is linear in the
positions: column k at sample i is Σ_l W[i, k, l] x_l (the same weights for x, y and z). For
white, isotropic position noise of standard deviation σ per coordinate the derivative errors
are Gaussian with covariance cov(δd_a, δd_b) = σ² ⟨W_a, W_b⟩ I₃ (:func:`column_weights` gives W,
the Gram matrix ⟨W_a, W_b⟩ includes the correlation of different orders and windows). Each
invariant f(r′, r″, r‴, r⁗) (docs/estimation.md, polyfit; κ = |r′×r″|/|r′|³ etc.) is linearised at the
estimate: var f ≈ σ² Σ_ab ⟨W_a, W_b⟩ (∇_a f · ∇_b f), with the gradients ∇_a f (3-vectors)
written out analytically (:mod:`signature.estimation.delta_method`).

The linearisation fails where the invariant is strongly nonlinear on the scale of the noise:
τ = (r′×r″)·r‴/|r′×r″|² when |r′×r″| is not well above its own noise (κ → 0, stops), where the
error distribution of τ has heavy tails; the describe rule ``max_rel_se`` marks τ undefined
there. The fit's bias is not in the delta method; :func:`projected_bias2` estimates its square
for κ and τ (bench/results/uncertainty.md measures the resulting calibration).

Units: the standard errors are in the channel's units (κ, τ: 1/L; κ_s, τ_s: 1/L²; speed L/s).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import as_strided, sliding_window_view
from numpy.polynomial import legendre as L
from trajsig.signature.estimation.delta_method import delta_se
from trajsig.signature.estimation.local_fit import fit_weights
from trajsig.signature.estimation.polyfit import (
    Spec,
    _edge_of,
    is_uniform,
    span,
    uniform_column_weights,
)
from trajsig.signature.estimation.se_grid import (
    fast_change,
    grid_end,
    grid_samples,
    grid_step,
    interpolate_grid,
    take_grid,
)

_BLOCK = 8192
"""Samples per block of the non-uniform weights (memory ∝ block × columns × window)."""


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
    out = np.zeros((at.size, len(specs), width))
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
            for o in np.unique(off).tolist():  # a few offsets (0 in the interior): slices
                same = off == o
                cols = slice(o, o + 2 * mm + 1)
                if same.all() and mask.all():
                    out[:, ks, cols] = wrows
                else:
                    out[dest[same][:, None], np.asarray(ks)[None, :], cols] = wrows[same]
    return start, out


SHARED_GRAM_MIN = 4096
"""Above this many evaluated samples :func:`invariant_se` passes the interior with its one
shared Gram matrix (scalar coefficients) and the edge samples separately; below, one pass over
all of them with a Gram matrix per sample costs less than three passes."""


@lru_cache(maxsize=256)
def _unit_gram(specs: tuple[Spec, ...]) -> np.ndarray:
    """(2R+1, K, K) Gram matrices ⟨W_a, W_b⟩ of the column weights at Δt = 1 s for every uniform
    trajectory of more than 2R+1 samples (R = :func:`span`): the rows of the first R samples, one
    interior sample and the last R (the order of :func:`~signature.estimation.polyfit.uniform_table`).
    Entry (a, b) scales as Δt^−(j_a + j_b). Cached; read-only."""
    big = span(specs)
    n0 = 2 * big + 2
    rows = np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)])
    w = uniform_column_weights(specs, n0, 1.0, rows)
    gram = np.einsum("bkl,bql->bkq", w, w)
    gram.setflags(write=False)
    return gram


def _uniform_gram(specs: Sequence[Spec], dt: float) -> np.ndarray:
    """:func:`_unit_gram` for the sample spacing ``dt`` (s), (2R+1, K, K) in 1/s^(j_a + j_b)."""
    specs = tuple(tuple(int(v) for v in s) for s in specs)
    j = np.array([s[2] for s in specs], dtype=np.float64)
    return _unit_gram(specs) * dt ** -(j[:, None] + j[None, :])


def invariant_se(t: np.ndarray, derivs: np.ndarray | Sequence[np.ndarray], specs: Sequence[Spec],
                 sigma: float, step: int = 1, close: bool = False) -> np.ndarray:
    """Delta-method standard errors of κ, κ_s, τ, τ_s and speed, (b, 5), at the samples
    :func:`~signature.estimation.se_grid.grid_samples` (N, R, ``step``, ``close``)
    (R = :func:`span`; step 1: every sample, b = N).

    Args:
        t: (N,) times, s (``step`` > 1 only for uniform times).
        derivs: (N, 5, 3) the derivative estimates the invariants were computed from, columns
            [r′, r″, r‴, r⁗, r‴ used for τ] (L/s^j), or those five (N, 3) arrays.
        specs: the five :data:`~signature.estimation.polyfit.Spec` that produced those columns.
        sigma: position-noise σ per coordinate, L.
        step, close: the grid (:func:`~signature.estimation.se_grid.grid_samples`).
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    d = [derivs[:, k] for k in range(5)] if isinstance(derivs, np.ndarray) else list(derivs)
    big = span(specs)
    gram = _uniform_gram(specs, (t[-1] - t[0]) / (n - 1)) if n > 2 * big + 1 and is_uniform(t) else None
    at = grid_samples(n, big, step, close)
    if gram is None or at.size <= SHARED_GRAM_MIN:  # short: one pass with a Gram matrix per sample
        return invariant_se_at(t, d, specs, sigma, at, gram)
    # the regular interior grid shares one Gram matrix; the edge samples (and the closing
    # interior sample) are passed with their own rows
    out = np.empty((at.size, 5))
    end = grid_end(n, big, close)
    k = at.size - big - (n - end)
    parts = ((slice(0, big), slice(0, big), gram[:big]),
             (slice(big, end, step), slice(big, big + k), gram[big:big + 1]),
             (slice(end, n), slice(big + k, at.size), gram[big + 1 - int(close):]))
    for src, dst, g in parts:
        delta_se([c[src] for c in d], g, sigma, out[dst])
    return out


def invariant_se_at(t: np.ndarray, d: Sequence[np.ndarray], specs: Sequence[Spec], sigma: float,
                    at: np.ndarray, gram: np.ndarray | None) -> np.ndarray:
    """(b, 5) delta-method standard errors at the samples ``at`` (b,) (:func:`invariant_se`);
    ``d`` the five (N, 3) derivative columns; ``gram`` the :func:`_uniform_gram` rows for
    uniform times, None otherwise (then the weights' own Gram matrices, by blocks)."""
    n = t.shape[0]
    out = np.empty((at.size, 5))
    if gram is not None:
        big = span(specs)
        row = np.where(at < big, at, np.where(at >= n - big, at - (n - big) + big + 1, big))
        return delta_se([c[at] for c in d], gram[row], sigma, out)
    for s in range(0, at.size, _BLOCK):
        sel = at[s:s + _BLOCK]
        _, w = column_weights(t, specs, sel)
        delta_se([c[sel] for c in d], np.einsum("bkl,bql->bkq", w, w), sigma, out[s:s + _BLOCK])
    return out


def reference_spec(spec: Spec) -> Spec:
    """The bias reference of a fit (m, p, j[, m_e, p_e]): degree p + 2 over max(m, ⌈(p+3)/2⌉)
    samples each side (the reference :func:`signature.estimation.noise.choose_windows` measures
    bias against), and at the edge samples degree p_e + 2 on the edge fit's own window."""
    m, p, j = (int(v) for v in spec[:3])
    me, pe = _edge_of(spec)
    return (max(m, (p + 3) // 2), p + 2, j, max(me, (pe + 3) // 2), pe + 2)


TAU_BIAS_MARGIN = 0.35
"""The ``margin`` of τ's :func:`projected_bias2`. One noise draw's squared-bias estimate
mean(e²) − v scatters by about √(2/K)·v (K effective independent terms in the local mean): over
noise draws its coefficient of variation is 1.4–1.7 on bench_polyfit's accuracy curves, and the
τ 2-se share there falls from 0.87–0.98 with the draw-averaged bias term to 0.77–0.84 with one
draw's. So τ keeps this × v of the noise part, a margin of about one such scatter (K ≈ 16). Measured
(bench/results/uncertainty.md, polyfit.md): 0.5 widens the long, nearly unbiased held-out curves
past the targets (median se / median error 3.1–3.3, share 0.992 at N = 400); κ gets no margin
(its shares are 0.95–0.99 without; with 0.5, 4 of 32 other-family κ rows exceed 0.99)."""

EDGE_BIAS_RADIUS = 2
"""At the edge samples the squared bias difference is averaged over this many samples each side
(of the same end only)."""
BIAS_RADIUS = 0.5
"""In the interior the squared bias difference is averaged over ± this × m samples."""


def local_positions(xyz: np.ndarray) -> np.ndarray:
    """(3, N) contiguous coordinate rows of the positions (N, 3) relative to the first one (the
    local origin of the fits, against rounding): the input of :func:`projected_bias2`."""
    xyz = np.asarray(xyz, dtype=np.float64)
    return np.subtract(xyz.T, xyz[0][:, None], order="C")


def projected_bias2(t: np.ndarray, local: np.ndarray,
                    terms: Sequence[tuple[np.ndarray, np.ndarray, Spec, float]],
                    sigma: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per term (axis, scale, spec, margin), (at, b2): the local squared bias b2 (b,) at the
    samples ``at`` (b,) of an invariant that depends on a derivative through axis·r⁽ʲ⁾/scale
    (τ: B·r‴/|r′×r″|; κ, to first order: N·r″/|r′|²), to add to its variance.

    The fit ``spec`` is compared with the reference fit of two degrees higher on the same window
    (:func:`reference_spec`), whose bias is of higher order: e = axis·(D − D_ref)/scale, whose
    noise variance v = σ²‖w − w_ref‖²/scale² is known exactly. The unbiased per-sample estimate
    e² − v of the squared bias is averaged over the samples within ± :data:`BIAS_RADIUS` × m
    and clipped at 0; evaluated at ``at`` = :func:`~signature.estimation.se_grid.grid_samples`
    (N, R, ⌈m/6⌉) (R the span of the fit and its reference), NaN where no finite estimate is in
    reach (the caller interpolates in between). The first and last
    m samples (edge fits: shifted windows, a different and much larger bias) are averaged only
    among themselves, over ± :data:`EDGE_BIAS_RADIUS` samples, so that their bias does not leak
    into the interior's error bars.

    Why squared, and why only ± m/2 (per-sample Monte Carlo diagnosis on the held-out min-jerk
    families, bench/results/uncertainty.md): the fit's bias of τ oscillates in sign along the
    curve with a period of about one window, so the previous estimate — the square of the
    *signed* e averaged over ± m — cancelled it (3× too small where the bias is largest,
    too-narrow bars there) while its unsubtracted noise part made the bars 5–50× the actual
    bias where the curve is nearly unbiased (median se / median error up to 3.4 for τ at
    N = 180). A wider average of e² is dominated by the large values near slow starts
    (± 1.5 m: 10 of 16 τ rows above the ratio 3).

    Args:
        t: (N,) times, s; local: (3, N) positions relative to the first, L
            (:func:`local_positions`).
        terms: per invariant, axis (N, 3) unit vectors; scale (N,) in the units that turn
            axis·r⁽ʲ⁾ into the invariant's; spec the derivative fit's (m, p, j[, m_e, p_e]);
            margin the fraction of v left in the estimate, (1 − margin)·v subtracted
            (:data:`TAU_BIAS_MARGIN`; 0 gives the unbiased estimate). Terms on the same grid
            share one filter pass over the positions.
        sigma: position-noise σ per coordinate, L.
    """
    n = t.shape[0]
    groups: dict[tuple[int, int], list[int]] = {}  # terms on one grid (span, step)
    for i, (_, _, spec, _) in enumerate(terms):
        groups.setdefault((span([spec, reference_spec(spec)]), grid_step(int(spec[0]))), []).append(i)
    out: list[tuple[np.ndarray, np.ndarray]] = [(np.empty(0, np.int64), np.empty(0))] * len(terms)
    for (big, step), idx in groups.items():
        at = grid_samples(n, big, step)
        diffs = _bias_differences(t, local, [terms[i][2] for i in idx], at, step)
        by_m: dict[int, list[tuple[int, np.ndarray]]] = {}  # one set of averaging reaches per m
        for i, (diff, gain2) in zip(idx, diffs, strict=True):
            axis, scale, spec, margin = terms[i]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                sc = take_grid(scale, big, step)
                e = np.einsum("ij,ij->i", take_grid(axis, big, step), diff) / sc
                e = e**2 - (1.0 - margin) * sigma**2 * gain2 / sc**2  # margin = 0: unbiased
            by_m.setdefault(int(spec[0]), []).append((i, e))
        for m, rows in by_m.items():
            b2 = _local_means(at, np.stack([e for _, e in rows]), m, n)
            for (i, _), b2_i in zip(rows, b2, strict=True):
                out[i] = (at, b2_i)
    return out


@lru_cache(maxsize=256)
def _unit_bias_filters(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """The weights w − w_ref of a fit minus its reference (:func:`reference_spec`) at Δt = 1 s for
    every uniform trajectory of more than 2R+1 samples, (2R+1, 2R+1) rows in the order of
    :func:`_unit_gram` (relative to each row's window start), and their squared norms (2R+1,).
    They scale as Δt^−j and Δt^−2j. Cached; read-only."""
    specs = (spec, reference_spec(spec))
    big = span(specs)
    n0 = 2 * big + 2
    w = uniform_column_weights(specs, n0, 1.0, np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)]))
    wd = w[:, 0] - w[:, 1]
    gain2 = np.einsum("bl,bl->b", wd, wd)
    for a in (wd, gain2):
        a.setflags(write=False)
    return wd, gain2


def _bias_differences(t: np.ndarray, x: np.ndarray, specs: Sequence[Spec], at: np.ndarray,
                      step: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per spec, D − D_ref (b, 3) at the samples ``at`` (the first R, every ``step``-th sample of
    the interior, the last R; or all) and the squared norms ‖w − w_ref‖² (b,) of its weights;
    ``x`` (3, N) :func:`local_positions`; every spec with the same R = span(spec, reference)."""
    n = t.shape[0]
    specs = [tuple(int(v) for v in spec) for spec in specs]
    big = span([specs[0], reference_spec(specs[0])])
    width = 2 * big + 1
    if n > width and is_uniform(t):  # cached filters; one filter for every inner sample
        dt = (t[-1] - t[0]) / (n - 1)
        filters = [_unit_bias_filters(spec) for spec in specs]
        wds = [unit_wd * dt ** -spec[2] for spec, (unit_wd, _) in zip(specs, filters, strict=True)]
        b_in = at.size - 2 * big
        inner = _strided_filter(x, np.stack([wd[big] for wd in wds]), step, b_in)  # (F, b_in, 3)
        out = []
        for f, (spec, wd, (_, unit_g2)) in enumerate(zip(specs, wds, filters, strict=True)):
            diff = np.empty((at.size, 3))
            diff[:big] = wd[:big] @ x[:, :width].T
            diff[at.size - big:] = wd[big + 1:] @ x[:, n - width:].T
            diff[big:at.size - big] = inner[f]
            gain2 = np.concatenate([unit_g2[:big], np.full(b_in, unit_g2[big]), unit_g2[big + 1:]])
            out.append((diff, gain2 * dt ** (-2 * spec[2])))
        return out
    out = []
    for spec in specs:
        start, w = column_weights(t, [spec, reference_spec(spec)], at)
        wd = w[:, 0] - w[:, 1]  # (b, L)
        diff = np.einsum("bl,blc->bc", wd, x.T[start[:, None] + np.arange(wd.shape[1])[None, :]])
        out.append((diff, np.sum(wd**2, axis=1)))
    return out


_FILTER_OUT = 16
"""Outputs per row of the blocked Toeplitz product of :func:`_strided_filter`."""


def _strided_filter(x: np.ndarray, w: np.ndarray, step: int, count: int) -> np.ndarray:
    """(F, count, C): Σ_l w[f, l]·x[c, k·step + l] for k < count, as dense matrix products: rows
    of x starting every :data:`_FILTER_OUT` × step samples (a strided view, no copy) times the
    matrix of the F filters' taps shifted by 0, step, 2·step, ... (one pass over x for all F);
    the last rows, which would reach past the end of x, from a zero-padded copy of its tail.
    ``x`` (C, ≥ (count − 1)·step + L), C contiguous coordinate rows; ``w`` (F, L) taps."""
    b = _FILTER_OUT
    nf, nw = w.shape
    hop = b * step
    nb = -(-count // b)
    row = (b - 1) * step + nw
    taps = np.zeros((row, nf, b))
    for r in range(b):
        taps[r * step:r * step + nw, :, r] = w.T
    taps = taps.reshape(row, nf * b)
    full = min(nb, max(0, (x.shape[1] - row) // hop + 1))  # rows inside x
    tail = np.zeros((x.shape[0], (nb - full - 1) * hop + row if nb > full else 0))
    if nb > full:  # the rest of x is shorter than one row
        tail[:, :x.shape[1] - full * hop] = x[:, full * hop:]
    out = np.empty((x.shape[0], nb, nf, b))
    for src, first, cnt in ((x, 0, full), (tail, full, nb - full)):
        if cnt:
            rows = as_strided(src, (src.shape[0], cnt, row), (src.strides[0], hop * src.itemsize,
                                                               src.itemsize), writeable=False)
            out[:, first:first + cnt] = (rows @ taps).reshape(src.shape[0], cnt, nf, b)
    return out.transpose(2, 1, 3, 0).reshape(nf, nb * b, x.shape[0])[:, :count]


def _local_means(at: np.ndarray, e: np.ndarray, m: int, n: int) -> np.ndarray:
    """Mean of the finite ``e`` within ± :data:`BIAS_RADIUS` × m samples in the interior and
    ± :data:`EDGE_BIAS_RADIUS` among the first (last) m samples, clipped at 0, per row of ``e``
    (F, b); NaN where no finite value is in reach. ``at`` (b,) sorted sample indices of ``e``."""
    ok = np.isfinite(e)
    edge = (at < m) | (at >= n - m)
    group = np.where(~edge, 1, np.where(at < n // 2, 0, 2))
    ev = np.where(ok, e, 0.0)
    b2 = np.full(e.shape, np.nan)
    # integer radii: the samples are integers, so ± floor(r) selects the same ones as ± r (and
    # the search needs no cast of ``at`` to float)
    for g, radius in ((0, EDGE_BIAS_RADIUS), (1, int(BIAS_RADIUS * m)), (2, EDGE_BIAS_RADIUS)):
        sel = np.flatnonzero(group == g)  # contiguous: at is sorted
        if sel.size == 0:
            continue
        lo, hi = _reach(at[sel], radius, n)
        a, z = sel[0], sel[-1] + 1
        zero = np.zeros((e.shape[0], 1))
        c_e = np.concatenate([zero, np.cumsum(ev[:, a:z], axis=1)], axis=1)
        c_n = np.concatenate([zero, np.cumsum(ok[:, a:z], axis=1, dtype=np.float64)], axis=1)
        cnt = c_n[:, hi] - c_n[:, lo]
        with np.errstate(divide="ignore", invalid="ignore"):
            b2[:, a:z] = np.where(cnt > 0, np.maximum((c_e[:, hi] - c_e[:, lo]) / cnt, 0.0), np.nan)
    return b2


GRID_MIN = 1500
"""From this many samples on :func:`standard_errors` uses the grid; below, evaluating every
sample costs less than the grid's fixed overhead (a timing loop, scaled helix, load ~10, grid /
every sample: 100 samples 3.2 / 2.3 ms, 1000: 3.3 / 3.1 ms, 2000: 3.7 / 4.9 ms, 2·10⁴: 10.6 /
15.3 ms) and the values are exactly those of every sample."""

BiasTerm = tuple[int, np.ndarray, np.ndarray, Spec, float]
"""A squared-bias term of :func:`standard_errors`: (channel k of the (·, 5) standard errors,
axis (N, 3), scale (N,), fit spec, margin), the arguments of :func:`projected_bias2`."""


def standard_errors(t: np.ndarray, xyz: np.ndarray, derivs: Sequence[np.ndarray], specs: Sequence[Spec],
                    bias: Sequence[BiasTerm], sigma: float, bias_factor: float = 1.0,
                    step: int | None = None) -> np.ndarray:
    """(N, 5) standard errors of κ, κ_s, τ, τ_s and speed: the delta method
    (:func:`invariant_se`) with the squared-bias terms ``bias`` × ``bias_factor`` added to the
    variances of their channels (a NaN bias counts as 0). Uniform times: the delta method on
    the grid of :mod:`signature.estimation.se_grid` (closed: its last interior sample too) and
    every sample of its fast-changing intervals, the variances interpolated linearly in between;
    a bias term on the same grid is added there, one on another grid is interpolated from its
    own (the values of evaluating every sample, up to the interpolation of the delta method).

    Args:
        t: (N,) times, s; xyz: (N, 3) positions, L.
        derivs: the five (N, 3) derivative columns of :func:`invariant_se`; specs: their specs.
        bias: the bias terms (:data:`BiasTerm`).
        sigma: position-noise σ per coordinate, L.
        bias_factor: the weight of the squared-bias terms.
        step: the delta method's grid step (samples); None: :func:`grid_step` of the smallest
            half-width of ``specs`` from :data:`GRID_MIN` samples on, 1 below; 1 evaluates every
            sample (the reference).

    Returns:
        (N, 5), a transposed view of C-contiguous (5, N) rows (each channel's column is
        contiguous).
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    big = span(specs)
    if step is None:
        step = grid_step(min(int(s[0]) for s in specs)) if n >= GRID_MIN else 1
    step = step if n > 2 * big + 1 and is_uniform(t) else 1
    at = grid_samples(n, big, step, close=True)
    step = step if at.size < n else 1
    var = np.square(invariant_se(t, derivs, specs, sigma, step, close=True).T, order="C")  # (5, b)
    extra = fast_change(at, var) if step > 1 else at[:0]  # the bias terms are linear in between
    local = local_positions(xyz)
    grids = [(k, at_b, b2, scale, spec) for (k, _, scale, spec, _), (at_b, b2)
             in zip(bias, projected_bias2(t, local, [term[1:] for term in bias], sigma), strict=True)]
    apart = []  # the bias terms on another grid: interpolated from their own to every sample
    for k, at_b, b2, scale, spec in grids:
        if step == 1 or (grid_step(int(spec[0])) == step and span([spec, reference_spec(spec)]) == big):
            var[k] += bias_factor * _bias_at(at, at_b, b2, take_grid(scale, big, step, close=True))
        else:
            apart.append((k, bias_factor * _bias_at(np.arange(n), at_b, b2, scale)))
    if step == 1:
        return np.sqrt(var, out=var).T
    out = interpolate_grid(var, n, big, step, close=True)
    for k, b2_all in apart:
        out[k] += b2_all
    if extra.size:  # every sample of those intervals evaluated: exact there
        gram = _uniform_gram(specs, (t[-1] - t[0]) / (n - 1))
        ve = np.square(invariant_se_at(t, derivs, specs, sigma, extra, gram).T, order="C")
        for k, at_b, b2, scale, _ in grids:
            ve[k] += bias_factor * _bias_at(extra, at_b, b2, scale[extra])
        out[:, extra] = ve
    return np.sqrt(out, out=out).T


def _bias_at(at: np.ndarray, at_b: np.ndarray, b2: np.ndarray, scale_at: np.ndarray) -> np.ndarray:
    """(b,) the squared bias b2, given at the samples ``at_b`` (:func:`projected_bias2`), at the
    samples ``at`` (sorted): linear interpolation between its finite values, 0 where the
    term's scale there, ``scale_at`` (b,), is not finite or no value is finite."""
    good = np.isfinite(b2)
    if not good.any():
        return np.zeros(at.size)
    if at_b.size == at.size and good.all() and np.array_equal(at_b, at):
        vals = b2
    else:
        vals = np.interp(at, at_b[good], b2[good])
    return np.where(np.isfinite(scale_at), vals, 0.0)


_REACH_SEARCH_MAX = 4096
"""Up to this many samples :func:`_reach` searches; above, a count over all N is cheaper."""


def _reach(ag: np.ndarray, radius: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """For sorted sample indices ``ag`` (b,) in [0, n): lo, hi (b,) such that ag[lo:hi] are the
    samples within ± ``radius`` of each (``searchsorted`` left of ag − r, right of ag + r).
    Many samples: by a running count of the samples below each index (one pass over n instead
    of 2·b binary searches into b)."""
    if ag.size <= _REACH_SEARCH_MAX:
        return np.searchsorted(ag, ag - radius, side="left"), np.searchsorted(ag, ag + radius, side="right")
    below = np.zeros(n + 1, dtype=np.int64)  # below[j] = number of samples < j
    below[ag + 1] = 1
    np.cumsum(below, out=below)
    return below[np.maximum(ag - radius, 0)], below[np.minimum(ag + radius + 1, n)]
