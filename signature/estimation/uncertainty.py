"""Per-sample standard errors of the polyfit invariants (first-order / delta method).

Every derivative estimate of :func:`signature.estimation.polyfit.fit_columns` is linear in the
positions: column k at sample i is Σ_l W[i, k, l] x_l (the same weights for x, y and z). For
white, isotropic position noise of standard deviation σ per coordinate the derivative errors
are Gaussian with covariance cov(δd_a, δd_b) = σ² ⟨W_a, W_b⟩ I₃ (:func:`column_weights` gives W,
the Gram matrix ⟨W_a, W_b⟩ includes the correlation of different orders and windows). Each
invariant f(r′, r″, r‴, r⁗) (docs/estimation.md, polyfit; κ = |r′×r″|/|r′|³ etc.) is linearised at the
estimate: var f ≈ σ² Σ_ab ⟨W_a, W_b⟩ (∇_a f · ∇_b f), with the gradients ∇_a f (3-vectors)
written out analytically in one compiled pass (:func:`_se_kernel`).

The linearisation fails where the invariant is strongly nonlinear on the scale of the noise:
τ = (r′×r″)·r‴/|r′×r″|² when |r′×r″| is not well above its own noise (κ → 0, stops), where the
error distribution of τ has heavy tails; the describe rule ``max_rel_se`` marks τ undefined
there. The fit's bias is not in the delta method; :func:`projected_bias2` estimates its square
for κ and τ (bench/results/uncertainty.md measures the resulting calibration).

Units: the standard errors are in the channel's units (κ, τ: 1/L; κ_s, τ_s: 1/L²; speed L/s).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba as nb
import numpy as np
from numpy.lib.stride_tricks import as_strided, sliding_window_view
from numpy.polynomial import legendre as L
from trajsig.signature.estimation.local_fit_kernel import fit_weights_kernel
from trajsig.signature.estimation.polyfit import MAX_DERIV, Spec, is_uniform, uniform_weights

_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
"""Reordering allowed in the compiled kernel; NaN and inf keep their IEEE meaning."""
_BLOCK = 8192
"""Samples per block of the non-uniform weights (memory ∝ block × columns × window)."""


def _edge_of(spec: Spec) -> tuple[int, int]:
    return (int(spec[3]), int(spec[4])) if len(spec) >= 5 else (int(spec[0]), int(spec[1]))


def span(specs: Sequence[Spec]) -> int:
    """R: every column's window for sample i lies in the 2R+1 samples starting at
    clip(i − R, 0, N − 2R − 1)."""
    return max(max(int(s[0]), _edge_of(s)[0]) for s in specs)


def fit_weights_at(t: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
                   j: int) -> np.ndarray:
    """(b, 2m+1) weights of the j-th derivative at samples ``at`` of the degree-p LS fits over the
    windows of 2m+1 samples centred at ``centres`` (the linear map of
    :func:`signature.estimation.polyfit.fit_at`), in 1/s^j. Compiled
    (:func:`signature.estimation.local_fit_kernel.fit_weights_kernel`); the numpy
    :func:`fit_weights_at_reference` gives the same to rounding."""
    return fit_weights_kernel(np.ascontiguousarray(t, dtype=np.float64),
                              np.ascontiguousarray(centres, dtype=np.int64),
                              np.ascontiguousarray(at, dtype=np.int64), int(m), int(p), int(j))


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
        derivative orders ≥ 1). Units 1/s^j.
    """
    t = np.asarray(t, dtype=np.float64)
    at = np.asarray(at, dtype=np.int64)
    n = t.shape[0]
    big = span(specs)
    width = 2 * big + 1
    start = np.clip(at - big, 0, n - width)
    out = np.zeros((at.size, len(specs), width))
    rows = np.arange(at.size)
    uniform = is_uniform(t)
    dt = (t[-1] - t[0]) / (n - 1)
    lo, hi = at, n - 1 - at
    for k, spec in enumerate(specs):
        m, p, j = (int(v) for v in spec[:3])
        me, pe = _edge_of(spec)
        if uniform:
            wk = uniform_weights(m, p, MAX_DERIV)[:, j, :] / (m * dt) ** j
            we = uniform_weights(me, pe, MAX_DERIV)[:, j, :] / (me * dt) ** j
            wle = 2 * me + 1
            near = np.minimum(lo, hi)
            a_lo = lo < min(m, me)
            a_hi = ~a_lo & (hi < min(m, me))
            cen_e = ~a_lo & ~a_hi & (near < m)
            cen = ~a_lo & ~a_hi & ~cen_e
            for mask, s0, wrows in (
                (a_lo, np.zeros_like(at), we[np.minimum(lo, wle - 1)]),
                (a_hi, np.full_like(at, n - wle), we[np.clip(wle - 1 - hi, 0, wle - 1)]),
                (cen_e, at - me, np.broadcast_to(we[me], (at.size, wle))),
                (cen, at - m, np.broadcast_to(wk[m], (at.size, 2 * m + 1))),
            ):
                if not mask.any():
                    continue
                off = (s0 - start)[mask]
                cols = off[:, None] + np.arange(wrows.shape[1])[None, :]
                out[rows[mask][:, None], k, cols] = wrows[mask]
        else:
            edge = (lo < m) | (hi < m)
            for mask, mm, pp in ((~edge, m, p), (edge, me, pe)) if (me, pe) != (m, p) else \
                    ((np.ones(at.size, bool), m, p),):
                if not mask.any():
                    continue
                sel = at[mask]
                centres = np.clip(sel, mm, n - 1 - mm)
                wrows = fit_weights_at(t, centres, sel, mm, pp, j)
                off = centres - mm - start[mask]
                cols = off[:, None] + np.arange(2 * mm + 1)[None, :]
                out[rows[mask][:, None], k, cols] = wrows
    return start, out


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _dot(a, b):  # pragma: no cover - compiled
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")
def _cross(a, b):  # pragma: no cover - compiled
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(cache=True, error_model="numpy", nogil=True, fastmath=_FASTMATH)
def _var(gram, g, d1, d2, d3, d4, d3t, c, e, g_cn2, g_v2, g_q, g_det3, g_det3t, g_det4,
         g_dot12):  # pragma: no cover - compiled
    """∇f·Gram·∇f for f(cn2, v2, q, det3, det3t, det4, dot12), gradients w.r.t. [r′ r″ r‴ r⁗ r‴_τ]."""
    gc = (2.0 * g_cn2 * c[0] + g_q * e[0] + g_det3 * d3[0] + g_det3t * d3t[0] + g_det4 * d4[0],
          2.0 * g_cn2 * c[1] + g_q * e[1] + g_det3 * d3[1] + g_det3t * d3t[1] + g_det4 * d4[1],
          2.0 * g_cn2 * c[2] + g_q * e[2] + g_det3 * d3[2] + g_det3t * d3t[2] + g_det4 * d4[2])
    ge = (g_q * c[0], g_q * c[1], g_q * c[2])
    a1 = _cross(d2, gc)
    a2 = _cross(d3, ge)
    g0 = (a1[0] + 2.0 * g_v2 * d1[0] + a2[0] + g_dot12 * d2[0],
          a1[1] + 2.0 * g_v2 * d1[1] + a2[1] + g_dot12 * d2[1],
          a1[2] + 2.0 * g_v2 * d1[2] + a2[2] + g_dot12 * d2[2])
    b1 = _cross(gc, d1)
    g1 = (b1[0] + g_dot12 * d1[0], b1[1] + g_dot12 * d1[1], b1[2] + g_dot12 * d1[2])
    b2 = _cross(ge, d1)
    g2 = (b2[0] + g_det3 * c[0], b2[1] + g_det3 * c[1], b2[2] + g_det3 * c[2])
    # g3 = g_det4·c, g4 = g_det3t·c
    cc = _dot(c, c)
    s = (gram[g, 0, 0] * _dot(g0, g0) + gram[g, 1, 1] * _dot(g1, g1) + gram[g, 2, 2] * _dot(g2, g2)
         + gram[g, 3, 3] * g_det4 * g_det4 * cc + gram[g, 4, 4] * g_det3t * g_det3t * cc)
    c0, c1, c2 = _dot(g0, c), _dot(g1, c), _dot(g2, c)
    s += 2.0 * (gram[g, 0, 1] * _dot(g0, g1) + gram[g, 0, 2] * _dot(g0, g2) + gram[g, 1, 2] * _dot(g1, g2))
    s += 2.0 * g_det4 * (gram[g, 0, 3] * c0 + gram[g, 1, 3] * c1 + gram[g, 2, 3] * c2)
    s += 2.0 * g_det3t * (gram[g, 0, 4] * c0 + gram[g, 1, 4] * c1 + gram[g, 2, 4] * c2)
    s += 2.0 * gram[g, 3, 4] * g_det4 * g_det3t * cc
    return s


@nb.njit(cache=True, error_model="numpy", nogil=True, fastmath=_FASTMATH)
def _se_kernel(d: np.ndarray, gram: np.ndarray, gidx: np.ndarray, sigma: float,
               out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[i] = σ·sqrt(∇f Gram ∇f) for f = κ, κ_s, τ, τ_s, speed; d (N, 5, 3) = [r′ r″ r‴ r⁗ r‴_τ]."""
    for i in range(d.shape[0]):
        d1 = (d[i, 0, 0], d[i, 0, 1], d[i, 0, 2])
        d2 = (d[i, 1, 0], d[i, 1, 1], d[i, 1, 2])
        d3 = (d[i, 2, 0], d[i, 2, 1], d[i, 2, 2])
        d4 = (d[i, 3, 0], d[i, 3, 1], d[i, 3, 2])
        d3t = (d[i, 4, 0], d[i, 4, 1], d[i, 4, 2])
        g = gidx[i]
        c = _cross(d1, d2)
        e = _cross(d1, d3)
        cn2 = _dot(c, c)
        cn = np.sqrt(cn2)
        v2 = _dot(d1, d1)
        v = np.sqrt(v2)
        q = _dot(c, e)
        det3 = _dot(c, d3)
        det3t = _dot(c, d3t)
        det4 = _dot(c, d4)
        dot12 = _dot(d1, d2)
        kap = cn / (v2 * v)
        taus = det4 / (cn2 * v) - 2.0 * det3 * q / (cn2 * cn2 * v)
        vk = _var(gram, g, d1, d2, d3, d4, d3t, c, e, 0.5 * kap / cn2, -1.5 * kap / v2,
                  0.0, 0.0, 0.0, 0.0, 0.0)
        vks = _var(gram, g, d1, d2, d3, d4, d3t, c, e,
                   -0.5 * q / (cn2 * cn * v2 * v2) - 1.5 * dot12 / (cn * v2 * v2 * v2),
                   -2.0 * q / (cn * v2 * v2 * v2) + 9.0 * dot12 * cn / (v2 * v2 * v2 * v2),
                   1.0 / (cn * v2 * v2), 0.0, 0.0, 0.0, -3.0 * cn / (v2 * v2 * v2))
        vt = _var(gram, g, d1, d2, d3, d4, d3t, c, e, -det3t / (cn2 * cn2), 0.0, 0.0, 0.0, 1.0 / cn2,
                  0.0, 0.0)
        vts = _var(gram, g, d1, d2, d3, d4, d3t, c, e,
                   -det4 / (cn2 * cn2 * v) + 4.0 * det3 * q / (cn2 * cn2 * cn2 * v),
                   -0.5 * taus / v2, -2.0 * det3 / (cn2 * cn2 * v), -2.0 * q / (cn2 * cn2 * v),
                   0.0, 1.0 / (cn2 * v), 0.0)
        out[i, 0] = sigma * np.sqrt(vk)
        out[i, 1] = sigma * np.sqrt(vks)
        out[i, 2] = sigma * np.sqrt(vt)
        out[i, 3] = sigma * np.sqrt(vts)
        out[i, 4] = sigma * np.sqrt(gram[g, 0, 0])  # ∇|r′| = T, |T| = 1


def invariant_se(t: np.ndarray, derivs: np.ndarray, specs: Sequence[Spec], sigma: float) -> np.ndarray:
    """Standard errors of κ, κ_s, τ, τ_s and speed at every sample, (N, 5).

    Args:
        t: (N,) times, s.
        derivs: (N, 5, 3) the derivative estimates the invariants were computed from, columns
            [r′, r″, r‴, r⁗, r‴ used for τ] (L/s^j).
        specs: the five :data:`~signature.estimation.polyfit.Spec` that produced those columns.
        sigma: position-noise σ per coordinate, L.
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    d = np.ascontiguousarray(derivs, dtype=np.float64)
    out = np.empty((n, 5))
    big = span(specs)
    if is_uniform(t) and n > 2 * big + 1:
        # interior samples share one Gram matrix; only the 2R edge samples differ
        at = np.concatenate([np.arange(big), [big], np.arange(n - big, n)])
        _, w = column_weights(t, specs, at)
        gram = np.einsum("bkl,bql->bkq", w, w)
        gidx = np.full(n, big, dtype=np.int64)
        gidx[:big] = np.arange(big)
        gidx[n - big:] = np.arange(big + 1, 2 * big + 1)
        _se_kernel(d, gram, gidx, float(sigma), out)
        return out
    for s in range(0, n, _BLOCK):
        e = min(n, s + _BLOCK)
        _, w = column_weights(t, specs, np.arange(s, e))
        gram = np.einsum("bkl,bql->bkq", w, w)
        _se_kernel(d[s:e], gram, np.arange(e - s), float(sigma), out[s:e])
    return out


def reference_spec(spec: Spec) -> Spec:
    """The bias reference of a fit (m, p, j[, m_e, p_e]): degree p + 2 over max(m, ⌈(p+3)/2⌉)
    samples each side (the reference :func:`signature.estimation.noise.choose_windows` measures
    bias against), and at the edge samples degree p_e + 2 on the edge fit's own window."""
    m, p, j = (int(v) for v in spec[:3])
    me, pe = _edge_of(spec)
    return (max(m, (p + 3) // 2), p + 2, j, max(me, (pe + 3) // 2), pe + 2)


EDGE_BIAS_RADIUS = 2
"""At the edge samples the squared bias difference is averaged over this many samples each side
(of the same end only)."""
BIAS_RADIUS = 0.5
"""In the interior the squared bias difference is averaged over ± this × m samples."""


def projected_bias2(t: np.ndarray, xyz: np.ndarray, axis: np.ndarray, scale: np.ndarray, spec: Spec,
                    sigma: float) -> np.ndarray:
    """(N,) local squared bias of an invariant that depends on a derivative through
    axis·r⁽ʲ⁾/scale (τ: B·r‴/|r′×r″|; κ, to first order: N·r″/|r′|²), to add to its variance.

    The fit ``spec`` is compared with the reference fit of two degrees higher on the same window
    (:func:`reference_spec`), whose bias is of higher order: e = axis·(D − D_ref)/scale, whose
    noise variance v = σ²‖w − w_ref‖²/scale² is known exactly. The unbiased per-sample estimate
    e² − v of the squared bias is averaged over the samples within ± :data:`BIAS_RADIUS` × m
    (evaluated at every ⌈m/6⌉-th sample and interpolated) and clipped at 0. The first and last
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
        t: (N,) times, s; xyz: (N, 3) positions, L.
        axis: (N, 3) unit vectors; scale: (N,) in the units that turn axis·r⁽ʲ⁾ into the
            invariant's; spec: the derivative fit's (m, p, j[, m_e, p_e]).
        sigma: position-noise σ per coordinate, L.
    """
    n = t.shape[0]
    m = int(spec[0])
    ref = reference_spec(spec)
    big = span([spec, ref])
    step = max(1, -(-m // 6))
    if n > 2 * big:
        at = np.concatenate([np.arange(big), np.arange(big, n - big, step), np.arange(n - big, n)])
    else:
        at = np.arange(n)
    x = np.asarray(xyz, dtype=np.float64) - xyz[0]
    inner = (at >= big) & (at < n - big)
    diff = np.empty((at.size, 3))
    if is_uniform(t) and inner.any():  # one filter for every inner sample (strided windows, no copy)
        _, w_in = column_weights(t, [spec, ref], at[inner][:1])
        wd_in = w_in[0, 0] - w_in[0, 1]
        b_in = int(np.count_nonzero(inner))
        for c in range(3):
            xc = np.ascontiguousarray(x[:, c])
            win = as_strided(xc[at[inner][0] - big:], (b_in, wd_in.size),
                             (step * xc.itemsize, xc.itemsize), writeable=False)
            diff[inner, c] = win @ wd_in
        gain2 = np.full(at.size, float(wd_in @ wd_in))
        rest = ~inner
    else:
        rest = np.ones(at.size, dtype=bool)
        gain2 = np.empty(at.size)
    start, w = column_weights(t, [spec, ref], at[rest])
    wd = w[:, 0] - w[:, 1]  # (b, L)
    gain2[rest] = np.sum(wd**2, axis=1)
    diff[rest] = np.einsum("bl,blc->bc", wd, x[start[:, None] + np.arange(wd.shape[1])[None, :]])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        e = np.einsum("ij,ij->i", axis[at], diff) / scale[at]
        e = e**2 - sigma**2 * gain2 / scale[at] ** 2  # unbiased for the squared bias
    ok = np.isfinite(e)
    edge = (at < m) | (at >= n - m)
    group = np.where(~edge, 1, np.where(at < n // 2, 0, 2))
    ev = np.where(ok, e, 0.0)
    b2 = np.full(at.size, np.nan)
    for g, radius in ((0, EDGE_BIAS_RADIUS), (1, BIAS_RADIUS * m), (2, EDGE_BIAS_RADIUS)):
        sel = np.flatnonzero(group == g)  # contiguous: at is sorted
        if sel.size == 0:
            continue
        ag = at[sel]
        c_e = np.concatenate([[0.0], np.cumsum(ev[sel])])
        c_n = np.concatenate([[0.0], np.cumsum(ok[sel].astype(np.float64))])
        lo = np.searchsorted(ag, ag - radius, side="left")
        hi = np.searchsorted(ag, ag + radius, side="right")
        cnt = c_n[hi] - c_n[lo]
        with np.errstate(divide="ignore", invalid="ignore"):
            b2[sel] = np.where(cnt > 0, np.maximum((c_e[hi] - c_e[lo]) / cnt, 0.0), np.nan)
    good = np.isfinite(b2)
    if not good.any():
        return np.full(n, np.nan)
    out = np.interp(np.arange(n), at[good], b2[good])
    return np.where(np.isfinite(scale), out, np.nan)
