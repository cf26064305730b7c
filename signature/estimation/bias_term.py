"""The local squared-bias term of the polyfit standard errors (:func:`projected_bias2`).

The delta method (:mod:`signature.estimation.uncertainty`) gives the noise part of an invariant's
error; the fit's bias is estimated here, for κ and τ, from the difference between each fit and a
reference fit of two degrees higher on the same window (:func:`reference_spec`), its noise part
subtracted and averaged locally. bench/results/uncertainty.md measures the resulting calibration.

Units: the squared biases are in the invariant's units squared (κ, τ: 1/L²).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import as_strided
from trajsig.signature.estimation.linear_weights import column_weights
from trajsig.signature.estimation.local_fit import reference_increment
from trajsig.signature.estimation.polyfit import Spec, _edge_of, is_uniform, span, uniform_column_weights
from trajsig.signature.estimation.se_grid import grid_samples, grid_step, take_grid


def reference_spec(spec: Spec) -> Spec:
    """The bias reference of a fit (m, p, j[, m_e, p_e]): degree p + 2 over max(m, ⌈(p+3)/2⌉)
    samples each side (the reference :func:`signature.estimation.noise.choose_windows` measures
    bias against), and at the edge samples degree p_e + 2 on the edge fit's own window."""
    return _reference(tuple(spec))


@lru_cache(maxsize=256)
def _reference(spec: Spec) -> Spec:
    """:func:`reference_spec` of a spec tuple, cached (a few µs of int conversions a call)."""
    m, p, j = (int(v) for v in spec[:3])
    me, pe = _edge_of(spec)
    return (max(m, (p + 3) // 2), p + 2, j, max(me, (pe + 3) // 2), pe + 2)


@lru_cache(maxsize=256)
def _bias_grid(spec: Spec) -> tuple[int, int]:
    """(R, step) of a fit's bias term: R the span of the fit and its reference, step
    :func:`~signature.estimation.se_grid.grid_step` of its half-width; cached."""
    return span([spec, _reference(spec)]), grid_step(int(spec[0]))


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
                    sigma: float, uniform: bool | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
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
        uniform: whether ``t`` is uniform (:func:`~signature.estimation.polyfit.is_uniform`), if
            the caller knows; None: tested here.
    """
    n = t.shape[0]
    uniform = is_uniform(t) if uniform is None else uniform
    groups: dict[tuple[int, int], list[int]] = {}  # terms on one grid (span, step)
    for i, (_, _, spec, _) in enumerate(terms):
        groups.setdefault(_bias_grid(tuple(spec)), []).append(i)
    out: list[tuple[np.ndarray, np.ndarray]] = [(np.empty(0, np.int64), np.empty(0))] * len(terms)
    for (big, step), idx in groups.items():
        at = grid_samples(n, big, step)
        diffs = dict(zip(idx, _bias_differences(t, local, [terms[i][2] for i in idx], at, step, uniform),
                         strict=True))
        by_m: dict[int, list[int]] = {}  # one set of averaging reaches per m
        for i in idx:
            by_m.setdefault(int(terms[i][2][0]), []).append(i)
        for m, rows in by_m.items():
            es = np.empty((len(rows), at.size))  # each term's e² − (1 − margin)·v, written in place
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                for e_out, i in zip(es, rows, strict=True):
                    axis, scale, _, margin = terms[i]
                    diff, gain2 = diffs[i]
                    sc = take_grid(scale, big, step)
                    ax = take_grid(axis, big, step)  # (b, 3): each grid row read once
                    e = (ax[:, 0] * diff[0] + ax[:, 1] * diff[1] + ax[:, 2] * diff[2]) / sc
                    # margin = 0: the unbiased estimate
                    np.subtract(e**2, (1.0 - margin) * sigma**2 * gain2 / sc**2, out=e_out)
            b2 = _local_means(at, es, m, n)
            for i, b2_i in zip(rows, b2, strict=True):
                out[i] = (at, b2_i)
    return out


@lru_cache(maxsize=256)
def _unit_bias_filters(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """The weights w − w_ref of a fit minus its reference (:func:`reference_spec`) at Δt = 1 s for
    every uniform trajectory of more than 2R+1 samples, (2R+1, 2R+1) rows (the first R samples,
    one interior sample, the last R; relative to each row's window start), and their squared
    norms (2R+1,). They scale as Δt^−j and Δt^−2j. Cached; read-only."""
    specs = (spec, reference_spec(spec))
    big = span(specs)
    n0 = 2 * big + 2
    w = uniform_column_weights(specs, n0, 1.0, np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)]))
    wd = w[:, 0] - w[:, 1]
    gain2 = np.einsum("bl,bl->b", wd, wd)
    for a in (wd, gain2):
        a.setflags(write=False)
    return wd, gain2


@lru_cache(maxsize=64)
def _scaled_bias_filters(specs: tuple[Spec, ...], dt: float, step: int
                         ) -> tuple[list[np.ndarray], list[np.ndarray], tuple[np.ndarray, int, int]]:
    """Per integer spec tuple of one grid (the same R), the filters w − w_ref (2R+1, 2R+1) and
    their squared norms (2R+1,) of :func:`_unit_bias_filters` at the sample spacing ``dt`` (s),
    and the taps of :func:`_strided_filter` for every spec's interior filter at ``step``: the
    same products as scaling them in every call, cached per (specs, Δt, step) (the recordings of
    one camera share Δt). Not to be written to."""
    filters = [_unit_bias_filters(spec) for spec in specs]
    wds = [unit_wd * dt ** -spec[2] for spec, (unit_wd, _) in zip(specs, filters, strict=True)]
    g2s = [unit_g2 * dt ** (-2 * spec[2]) for spec, (_, unit_g2) in zip(specs, filters, strict=True)]
    big = (wds[0].shape[0] - 1) // 2
    return wds, g2s, _filter_taps(np.stack([wd[big] for wd in wds]), step)


def _bias_differences(t: np.ndarray, x: np.ndarray, specs: Sequence[Spec], at: np.ndarray,
                      step: int, uniform: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per spec, D − D_ref (3, b) coordinate-major at the samples ``at`` (the first R, every
    ``step``-th sample of the interior, the last R; or all) and the squared norms ‖w − w_ref‖²
    (b,) of its weights; ``x`` (3, N) :func:`local_positions`; every spec with the same
    R = span(spec, reference); ``uniform`` whether ``t`` is uniform."""
    n = t.shape[0]
    specs = [tuple(map(int, spec)) for spec in specs]
    big = _bias_grid(specs[0])[0]
    width = 2 * big + 1
    if n > width and uniform:  # cached filters; one filter for every inner sample
        wds, g2s, taps = _scaled_bias_filters(tuple(specs), float((t[-1] - t[0]) / (n - 1)), step)
        b_in = at.size - 2 * big
        out = []
        inner = np.empty((len(specs), 3, b_in))  # contiguous: the filter's writes are ~1.5x faster
        _strided_filter(x, None, step, inner, taps)
        diffs = np.empty((len(specs), 3, at.size))
        diffs[:, :, big:at.size - big] = inner
        for diff, wd, g2 in zip(diffs, wds, g2s, strict=True):
            diff[:, :big] = x[:, :width] @ wd[:big].T
            diff[:, at.size - big:] = x[:, n - width:] @ wd[big + 1:].T
            out.append((diff, np.concatenate([g2[:big], np.full(b_in, g2[big]), g2[big + 1:]])))
        return out
    out: list[tuple[np.ndarray, np.ndarray]] = [(np.empty(0), np.empty(0))] * len(specs)
    fits: dict[tuple[int, ...], list[int]] = {}  # the specs of one fit share one increment
    for i, spec in enumerate(specs):
        fits.setdefault((spec[0], spec[1], *_edge_of(spec)), []).append(i)
    for idx in fits.values():
        for i, res in zip(idx, _nonuniform_differences(t, x, [specs[i] for i in idx], at), strict=True):
            out[i] = res
    return out


def _nonuniform_differences(t: np.ndarray, x: np.ndarray, specs: Sequence[Spec],
                            at: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`_bias_differences` for non-uniform times of specs of one fit (the same m, p and
    edge fit; their orders j differ): per spec D − D_ref (3, b) and ‖w − w_ref‖² (b,). Where
    the reference keeps the fit's windows (its half-width, main and edge), fit and reference
    share their orthonormal bases up to degree p, so the difference is the reference's two
    extra terms (:func:`~signature.estimation.local_fit.reference_increment`, continuing the
    stored recurrence, every order in one pass; no weight rows); otherwise from both fits'
    weights."""
    m, p = int(specs[0][0]), int(specs[0][1])
    me, pe = _edge_of(specs[0])
    ref = reference_spec(specs[0])
    n = t.shape[0]
    if ref[0] != m or ref[3] != me:  # a wider reference window: the weights themselves
        out = []
        for spec in specs:
            start, w = column_weights(t, [spec, reference_spec(spec)], at)
            wd = w[:, 0] - w[:, 1]  # (b, L)
            diff = np.einsum("bl,blc->cb", wd, x.T[start[:, None] + np.arange(wd.shape[1])[None, :]])
            out.append((diff, np.sum(wd**2, axis=1)))
        return out
    js = tuple(int(spec[2]) for spec in specs)
    diff = np.empty((len(js), 3, at.size))
    gain2 = np.empty((len(js), at.size))
    edge = (at < m) | (at > n - 1 - m)
    parts = (((~edge, m, p, ref[1]), (edge, me, pe, ref[4])) if (me, pe) != (m, p)
             else ((slice(None), m, p, ref[1]),))
    for sel, mm, pp, p_ref in parts:
        samples = at[sel]
        if samples.size:
            inc, g2 = reference_increment(t, x.T, samples, mm, pp, p_ref - pp, js)
            diff[:, :, sel] = -inc.transpose(0, 2, 1)  # D − D_ref = −(D_ref − D)
            gain2[:, sel] = g2
    return list(zip(diff, gain2, strict=True))


_FILTER_OUT = 16
"""Outputs per row of the blocked Toeplitz product of :func:`_strided_filter`."""


def _filter_taps(w: np.ndarray, step: int) -> tuple[np.ndarray, int, int]:
    """The matrix of :func:`_strided_filter` for the taps ``w`` (F, L) at ``step``: every
    filter's taps shifted by 0, step, 2·step, ... ((B − 1)·step + L, F·B), with F and L."""
    b = _FILTER_OUT
    nf, nw = w.shape
    row = (b - 1) * step + nw
    taps = np.zeros((row, nf, b))
    shifts = np.arange(b)[:, None]
    taps[shifts * step + np.arange(nw), :, shifts] = w.T  # output r: the taps from r·step on
    return taps.reshape(row, nf * b), nf, nw  # every filter in one product: one pass over x


def _strided_filter(x: np.ndarray, w: np.ndarray | None, step: int, out: np.ndarray,
                    taps: tuple[np.ndarray, int, int] | None = None) -> None:
    """out (F, C, count) = Σ_l w[f, l]·x[c, k·step + l] for k < count, as dense matrix products:
    rows of x starting every :data:`_FILTER_OUT` × step samples (a strided view, no copy) times
    the matrix of every filter's taps shifted by 0, step, 2·step, ... (one product for all F),
    copied into ``out`` by runs of :data:`_FILTER_OUT` contiguous outputs (coordinate-major: no
    4-D transposed copy); the last rows, which would reach past the end of x, from a
    zero-padded copy of its tail. ``x`` (C, ≥ (count − 1)·step + L), C contiguous coordinate
    rows; ``w`` (F, L) taps, or ``taps`` their :func:`_filter_taps` at ``step``."""
    b = _FILTER_OUT
    taps_m, nf, nw = _filter_taps(w, step) if taps is None else taps
    count = out.shape[2]
    hop = b * step
    nb = -(-count // b)
    row = (b - 1) * step + nw
    full = min(nb, max(0, (x.shape[1] - row) // hop + 1))  # rows inside x
    if full * b > count:  # the last full row would write past ``count``: from the tail instead
        full -= 1
    tail = np.zeros((x.shape[0], (nb - full - 1) * hop + row if nb > full else 0))
    if nb > full:  # the rest of x is shorter than one row
        rest = min(x.shape[1] - full * hop, tail.shape[1])
        tail[:, :rest] = x[:, full * hop:full * hop + rest]
    c = x.shape[0]
    for src, first, cnt in ((x, 0, full), (tail, full, nb - full)):
        if not cnt:
            continue
        rows = as_strided(src, (c, cnt, row), (src.strides[0], hop * src.itemsize, src.itemsize),
                          writeable=False)
        res = (rows @ taps_m).reshape(c, cnt, nf, b)
        k0, k1 = first * b, min(count, (first + cnt) * b)
        for f in range(nf):  # runs of b contiguous outputs; those past ``count`` dropped
            if k1 - k0 == cnt * b:
                out[f, :, k0:k1].reshape(c, cnt, b)[...] = res[:, :, f]
            else:
                out[f, :, k0:k1] = res[:, :, f].reshape(c, cnt * b)[:, :k1 - k0]


def _local_means(at: np.ndarray, e: np.ndarray, m: int, n: int) -> np.ndarray:
    """Mean of the finite ``e`` within ± :data:`BIAS_RADIUS` × m samples in the interior and
    ± :data:`EDGE_BIAS_RADIUS` among the first (last) m samples, clipped at 0, per row of ``e``
    (F, b); NaN where no finite value is in reach. ``at`` (b,) sorted sample indices of ``e``:
    the three groups (first m, interior, last m; split at N/2 when 2m > N) are contiguous runs.
    When every value is finite (the usual case) the counts are the reaches' lengths and no
    masks are made (the same operations on the values, so the same bits); a group of
    consecutive samples (the ends, and every group of a step-1 grid) then needs no search
    (:func:`_run_means`)."""
    if 2 * m <= n:
        cut0, cut1 = (int(c) for c in np.searchsorted(at, [m, n - m]))
    else:
        cut0 = cut1 = int(np.searchsorted(at, n // 2))
    finite = bool(np.isfinite(e).all())
    ok = None if finite else np.isfinite(e)
    ev = e if ok is None else np.where(ok, e, 0.0)
    b2 = np.empty(e.shape)
    size = at.size
    groups = [(0, cut0, EDGE_BIAS_RADIUS), (cut0, cut1, int(BIAS_RADIUS * m)), (cut1, size, EDGE_BIAS_RADIUS)]
    if (ok is None and 0 < cut0 <= cut1 and cut0 == size - cut1 and at[cut0 - 1] == cut0 - 1
            and at[size - 1] - at[cut1] == cut0 - 1):
        # both ends are runs of cut0 consecutive samples: their running sums and means in one
        # pass over the stacked rows (each row's cumulative sum is sequential: the same bits)
        f = e.shape[0]
        c_e = np.empty((2 * f, cut0 + 1))
        c_e[:, 0] = 0.0
        np.cumsum(np.concatenate((ev[:, :cut0], ev[:, cut1:])), axis=1, out=c_e[:, 1:])
        res = np.empty((2 * f, cut0))
        _run_means(c_e, cut0, EDGE_BIAS_RADIUS, res)
        b2[:, :cut0], b2[:, cut1:] = res[:f], res[f:]
        groups = groups[1:2]
    # integer radii: the samples are integers, so ± floor(r) selects the same ones as ± r (and
    # the search needs no cast of ``at`` to float)
    for a, z, radius in groups:
        if z == a:
            continue
        c_e = np.empty((e.shape[0], z - a + 1))
        c_e[:, 0] = 0.0
        np.cumsum(ev[:, a:z], axis=1, out=c_e[:, 1:])
        if ok is None and at[z - 1] - at[a] == z - a - 1:  # consecutive samples, all finite
            _run_means(c_e, z - a, radius, b2[:, a:z])
            continue
        lo, hi = _reach(at[a:z], radius)
        if ok is None:  # every sample reaches itself: counts ≥ 1
            _window_means(c_e, lo, hi, b2[:, a:z])
            continue
        c_n = np.empty_like(c_e)
        c_n[:, 0] = 0.0
        np.cumsum(ok[:, a:z], axis=1, dtype=np.float64, out=c_n[:, 1:])
        cnt = c_n[:, hi] - c_n[:, lo]
        with np.errstate(divide="ignore", invalid="ignore"):
            b2[:, a:z] = np.where(cnt > 0, np.maximum((c_e[:, hi] - c_e[:, lo]) / cnt, 0.0), np.nan)
    return b2


def _run_means(c: np.ndarray, length: int, radius: int, out: np.ndarray) -> None:
    """:func:`_window_means` of a run of ``length`` consecutive samples, reach ± ``radius``
    samples (lo = max(k − radius, 0), hi = min(k + radius + 1, length) at position k, what
    :func:`_reach` finds there), without the search and the regularity check: the sums of the
    full reaches as slices of c, the clipped ones at the run's ends gathered (every value
    max((c[hi] − c[lo])/(hi − lo), 0), so the same bits as :func:`_window_means`)."""
    mid0, mid1 = radius, length - radius  # positions whose reach is not clipped
    if mid1 > mid0:
        full = c[:, 2 * radius + 1:length + 1] - c[:, :length - 2 * radius]
        np.maximum(full / float(2 * radius + 1), 0.0, out=out[:, mid0:mid1])
    ends, lo, hi, cnt = _run_reaches(length, radius)
    out[:, ends] = np.maximum((c[:, hi] - c[:, lo]) / cnt, 0.0)


@lru_cache(maxsize=256)
def _run_reaches(length: int, radius: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The clipped positions of :func:`_run_means` (the first and last ``radius`` of a run of
    ``length``, or all), their reaches lo, hi and counts hi − lo (float); cached, read-only."""
    mid0, mid1 = radius, length - radius
    ends = np.concatenate((np.arange(mid0), np.arange(mid1, length))) if mid1 > mid0 else np.arange(length)
    lo, hi = np.maximum(ends - radius, 0), np.minimum(ends + radius + 1, length)
    cnt = (hi - lo).astype(np.float64)
    for a in (ends, lo, hi, cnt):
        a.setflags(write=False)
    return ends, lo, hi, cnt


def _window_means(c: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray) -> None:
    """out (F, b) = max((c[:, hi] − c[:, lo])/(hi − lo), 0) for the running sums c (F, b + 1)
    and reaches lo, hi (b,) (:func:`_reach`). Where the reach is ± q positions at every sample
    between the first and last q (a regular grid) those sums are slices of c, not gathers (the
    same operations on the same values)."""
    b = lo.size
    q = int(hi[b // 2] - lo[b // 2] - 1) // 2
    i0, i1 = q, b - q - 1
    if i1 - i0 > 2 * q + 2 and np.array_equal(lo[i0:i1], np.arange(0, i1 - i0)) and \
            np.array_equal(hi[i0:i1], np.arange(2 * q + 1, i1 - i0 + 2 * q + 1)):
        np.maximum((c[:, 2 * q + 1:i1 + q + 1] - c[:, :i1 - q]) / float(2 * q + 1), 0.0, out=out[:, i0:i1])
        ends = np.concatenate((np.arange(i0), np.arange(i1, b)))  # np.r_ costs ~4x that here
        lo, hi = lo[ends], hi[ends]
        out[:, ends] = np.maximum((c[:, hi] - c[:, lo]) / (hi - lo).astype(np.float64), 0.0)
        return
    np.maximum((c[:, hi] - c[:, lo]) / (hi - lo).astype(np.float64), 0.0, out=out)


def bias_at(at: np.ndarray, at_b: np.ndarray, b2: np.ndarray, finite_at: np.ndarray) -> np.ndarray:
    """(b,) the squared bias b2, given at the samples ``at_b`` (:func:`projected_bias2`), at the
    samples ``at`` (sorted): linear interpolation between its finite values, 0 where the
    term's scale there is not finite (``finite_at`` (b,) False) or no value is finite. Where
    ``at`` starts with the samples of ``at_b`` (the same grid up to its last samples) those
    values are taken as they are (what the interpolation gives at its nodes) and only the rest
    is interpolated."""
    good = np.isfinite(b2)
    if not good.any():
        return np.zeros(at.size)
    if good.all():
        k = min(at.size, at_b.size)
        same = at[:k] == at_b[:k]
        first = k if same.all() else int(np.argmin(same))  # the common prefix
        vals = np.empty(at.size)
        vals[:first] = b2[:first]
        if first < at.size:
            vals[first:] = np.interp(at[first:], at_b, b2)
    else:
        vals = np.interp(at, at_b[good], b2[good])
    return np.where(finite_at, vals, 0.0)


_REACH_SEARCH_MAX = 4096
"""Up to this many samples :func:`_reach` searches; above, it guesses and checks."""


def _reach(ag: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """For sorted distinct sample indices ``ag`` (b,): lo, hi (b,) such that ag[lo:hi] are the
    samples within ± ``radius`` of each (``searchsorted`` left of ag − r, right of ag + r).
    Many samples (over :data:`_REACH_SEARCH_MAX`): guessed from the spacing at the middle (on a
    regular grid of step s the reach is ± ⌊r/s⌋ positions), checked at every sample against its
    neighbours, and searched only where the guess is wrong (near runs of another spacing)."""
    b = ag.size
    if b <= max(_REACH_SEARCH_MAX, 1):
        return np.searchsorted(ag, ag - radius, side="left"), np.searchsorted(ag, ag + radius, side="right")
    q = radius // max(1, int(ag[b // 2 + 1] - ag[b // 2]))
    if 2 * q + 2 > b:  # a reach of about every sample: the guess's clipped slices would not fit
        return np.searchsorted(ag, ag - radius, side="left"), np.searchsorted(ag, ag + radius, side="right")
    lo, hi = np.arange(-q, b - q), np.arange(q + 1, b + q + 1)
    lo[:q], hi[b - q - 1:] = 0, b  # clipped to [0, b] (by slices: np.maximum is ~20× slower here)
    first, last = ag - radius, ag + radius
    lo_ok = ag[lo] >= first
    lo_ok[q + 1:] &= ag[lo[q + 1:] - 1] < first[q + 1:]  # lo > 0 from q + 1 on
    hi_ok = ag[hi - 1] <= last
    hi_ok[:b - q - 1] &= ag[hi[:b - q - 1]] > last[:b - q - 1]  # hi < b below b − q − 1
    for idx, ok, side, bound in ((lo, lo_ok, "left", first), (hi, hi_ok, "right", last)):
        wrong = np.flatnonzero(~ok)
        if wrong.size:
            idx[wrong] = np.searchsorted(ag, bound[wrong], side=side)
    return lo, hi
