"""The interior half of the polyfit window rule (:func:`window_choice.choose_windows`): per
candidate (m, p) and derivative order, the mean square difference of the fit and its degree-(p+2)
reference at interior centres, and the MSE estimated from it.

Uniform timestamps: the degree-p and degree-(p+2) fits of one window differ by the window's
orthonormal-polynomial terms p+1 and p+2 (:mod:`signature.estimation.ortho`), so one projection
of the data per half-width measures the bias of every candidate degree; the data-independent
filter norms are cached per candidate set (:func:`_interior_tables`). Non-uniform timestamps fit
every candidate window against the real times, every degree of a half-width from one recurrence
(:func:`local_fit.fits_by_degree`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.local_fit import fits_by_degree
from trajsig.signature.estimation.local_fit_kernels import compile_for
from trajsig.signature.estimation.local_fit_kernels import work as fit_work
from trajsig.signature.estimation.ortho import TIE_RTOL, near_tie_within, window_basis
from trajsig.signature.estimation.polyfit import MAX_DERIV, uniform_weights
from trajsig.signature.estimation.window_interior_kernel import interior_stats_compiled, rounding_flip_kernel
from trajsig.signature.estimation.work_arrays import work_array

ROUNDING_FACTOR = 8.0
"""Rounding of a centre's bias difference D from data of amplitude |x|, in units of
eps·|x|·(its basis derivatives' weights) (:func:`rounding_could_flip`). Empirical: the measured
differences of numpy's and the compiled measurement reach 2.36 of these units (median 0.39–0.52)
on 326 passes of test curves and Auslan signs (bench/results/short_kernel.md part 5), so 8 is a
margin of 3.4 over the largest, not a worst-case bound."""


FAR_RTOL = 1e-7
"""Rounding that :func:`rounding_could_flip` allows on an MSE that no choice can reach (one more than
1e-6 above the running minimum of the earlier candidates)."""


def _reference(m: int, p: int) -> int:
    """Half-width of the degree-(p+2) reference fit of the interior bias estimate of (m, p)."""
    return max(m, (p + 3) // 2)


@lru_cache(maxsize=64)
def _interior_tables(cands: tuple[tuple[int, int], ...]) -> dict[str, np.ndarray]:
    """Data-independent parts of the interior MSE of every candidate, per sample spacing (multiply
    order j by Δt^(−2j)): ``nw`` ‖w‖², ``nd`` ‖w − w_ref‖², ``amp2`` the end-point amplification
    ‖w_end‖²/‖w_centre‖² (all (K, J+1)), and the candidates' m, p, reference m (K,); ``same``
    (K,) where m_ref = m, ``terms`` the orthonormal-basis terms (m, l) their bias differences use
    and ``term_col`` the column of each such candidate's (m, p + 1) among them, ``g11``, ``g12``,
    ``g22`` (K', J+1) the weights of its two coefficients' mean squares and mean product
    (g₁², 2g₁g₂, g₂² of the terms' centre derivatives, ÷ m^(2j)) and ``same_at`` its index;
    ``direct`` the (m, p, m_ref) of the others, ``direct_at`` their index (:func:`_interior_sq`)."""
    k = len(cands)
    nw, nd, amp2 = (np.empty((k, MAX_DERIV + 1)) for _ in range(3))
    for i, (m, p) in enumerate(cands):
        # the degree-p filter of derivative j at offset e is Σ_{l≤p} d^j q_l(u_e) q_l (the
        # window's orthonormal basis, ortho.window_basis), so its squared norm is Σ_{l≤p} (d^j q_l(u_e))²
        basis = window_basis(m)
        mr = _reference(m, p)
        per_m = float(m) ** (-2.0 * np.arange(MAX_DERIV + 1))
        centre2 = basis.centre[:, :p + 1] ** 2
        nw[i] = np.sum(centre2, axis=1) * per_m
        amp2[i] = np.sum(basis.rows[0, :, :p + 1] ** 2, axis=1) / np.sum(centre2, axis=1)
        if mr == m:  # the difference from degree p + 2 on the same window: terms p+1, p+2
            nd[i] = np.sum(basis.centre[:, p + 1:p + 3] ** 2, axis=1) * per_m
        else:  # the reference on a wider window (a few small m): the two filters themselves
            scale = float(m) ** np.arange(MAX_DERIV + 1)[:, None]
            wpad = np.zeros((MAX_DERIV + 1, 2 * mr + 1))
            wpad[:, mr - m:mr + m + 1] = uniform_weights(m, p, MAX_DERIV)[m] / scale
            wr = uniform_weights(mr, p + 2, MAX_DERIV)[mr] / float(mr) ** np.arange(MAX_DERIV + 1)[:, None]
            nd[i] = np.sum((wpad - wr) ** 2, axis=1)
    ms = np.array([m for m, _ in cands])
    ps = np.array([p for _, p in cands])
    mrs = np.array([_reference(m, p) for m, p in cands])
    same = ms == mrs
    # the orthonormal coefficients l = p+1, p+2 of every candidate with m_ref = m, each (m, l)
    # once, in order, so that (m, p + 2) is the column after (m, p + 1)
    terms = tuple(sorted({(int(m), int(p) + k) for m, p in zip(ms[same], ps[same], strict=True)
                          for k in (1, 2)}))
    index = {term: k for k, term in enumerate(terms)}
    term_col = np.array([index[(int(m), int(p) + 1)] for m, p in zip(ms[same], ps[same], strict=True)],
                        dtype=np.int64)
    # g·S·g of _interior_sq: the centre derivatives of terms p+1, p+2 (per unit half-width)
    g1, g2 = (np.stack([window_basis(int(m)).centre[:, int(p) + k] for m, p in zip(ms[same], ps[same],
                                                                                  strict=True)])
              for k in (1, 2))
    # rounding scale of one centre's difference D per unit amplitude and Δt (order j × Δt^−j):
    # ROUNDING_FACTOR·eps·|x| times the weights of its basis terms (empirical: rounding_could_flip)
    per_m = np.arange(MAX_DERIV + 1)[None, :]
    rnd = np.empty((k, MAX_DERIV + 1))
    rnd[same] = (np.abs(g1) + np.abs(g2)) / ms[same][:, None].astype(np.float64) ** per_m
    for i in np.flatnonzero(~same):
        m, p, mr = int(ms[i]), int(ps[i]), int(mrs[i])
        rnd[i] = (np.linalg.norm(uniform_weights(m, p, MAX_DERIV)[m], axis=1) / float(m) ** per_m[0]
                  + np.linalg.norm(uniform_weights(mr, p + 2, MAX_DERIV)[mr], axis=1) / float(mr) ** per_m[0])
    rnd *= ROUNDING_FACTOR * np.finfo(np.float64).eps
    out = {"nw": nw, "nd": nd, "amp2": amp2, "m": ms, "p": ps, "mr": mrs, "rounding": rnd,
           "term_col": term_col, "g11": g1 * g1, "g12": 2.0 * g1 * g2, "g22": g2 * g2,
           "m_same": ms[same][:, None], "same_at": np.flatnonzero(same), "direct_at": np.flatnonzero(~same)}
    for v in out.values():
        v.setflags(write=False)
    out["terms"] = terms
    out["direct"] = tuple((int(m), int(p), int(mr)) for m, p, mr in zip(ms[~same], ps[~same], mrs[~same],
                                                                       strict=True))
    return out


def _centred_fit(win: np.ndarray, m: int, p: int, dt: float) -> np.ndarray:
    """(c, J+1, 3) centred degree-p fits over 2m+1 samples at the centres of ``win``
    (:func:`ortho.windows`, half-width ≥ m; uniform Δt)."""
    w = uniform_weights(m, p, MAX_DERIV)[m] / (m * dt) ** np.arange(MAX_DERIV + 1)[:, None]
    big = (win.shape[0] - 1) // 2
    return (w @ win[big - m:big + m + 1]).reshape(MAX_DERIV + 1, -1, 3).transpose(1, 0, 2)


@lru_cache(maxsize=64)
def _stacked_bases(terms: tuple[tuple[int, int], ...], big: int) -> np.ndarray:
    """(2·big+1, S) the orthonormal basis polynomials ``terms`` = ((m, l), ...) side by side, for
    one projection of every window at once: each q_l of half-width m in the rows of its window,
    centred in the widest (zero elsewhere). Cached; read-only."""
    qs = np.zeros((2 * big + 1, len(terms)))
    for col, (m, ell) in enumerate(terms):
        qs[big - m:big + m + 1, col] = window_basis(m).q[:, ell]
    qs.setflags(write=False)
    return qs


def _interior_sq(x: np.ndarray, centres: np.ndarray, tables: dict[str, np.ndarray], dt: float,
                 bn: np.ndarray | None, win: np.ndarray, coefs: dict, compiled: bool = False) -> np.ndarray:
    """(K, J+1) mean over the centres of |D(m,p) − D(m_ref,p+2)|² per candidate and order, the
    order-3 difference projected on the binormal ``bn`` (c, 3) when given (uniform Δt).

    With m_ref = m the difference is the two orthonormal-basis terms l = p+1, p+2, so its mean
    square is g·S·g with S the 2×2 mean Gram matrix of those two coefficients over the centres:
    one matrix product projects the windows onto every half-width's basis at once
    (:func:`_stacked_bases`), and each candidate reads its two coefficients' mean squares and
    mean product (their weights cached in ``tables``); the few candidates with m_ref > m are
    computed directly. ``win``: :func:`ortho.windows` of the centres; ``coefs`` caches the
    projections (and the direct differences) for the second pass. ``compiled``: the window
    statistics by :func:`window_interior_kernel.interior_stats_compiled` (the same to rounding;
    both passes of a choice must use the same)."""
    c = centres.size
    if compiled:
        mean_sq, mean_cross, direct_sq = interior_stats_compiled(win, tables, c, dt, bn, coefs)
    else:
        mean_sq, mean_cross, direct_sq = _interior_stats(centres, tables, dt, bn, win, coefs)
    sq = np.empty((tables["m"].size, MAX_DERIV + 1))
    col = tables["term_col"]
    sq[tables["same_at"]] = (tables["g11"] * mean_sq[col][:, None] + tables["g12"] * mean_cross[col][:, None]
                             + tables["g22"] * mean_sq[col + 1][:, None]) / (tables["m_same"] * dt) ** (
                                 2 * np.arange(MAX_DERIV + 1))
    if direct_sq is not None:
        sq[tables["direct_at"]] = direct_sq
    return sq


def _interior_stats(centres: np.ndarray, tables: dict[str, np.ndarray], dt: float, bn: np.ndarray | None,
                    win: np.ndarray, coefs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The window statistics of :func:`_interior_sq` by numpy: per stacked basis column (S,) the
    mean square of its coefficients and the mean product with the next column's, and the direct
    candidates' (D, J+1) mean squared differences (None without direct candidates)."""
    c = centres.size
    big = (win.shape[0] - 1) // 2
    qs = _stacked_bases(tables["terms"], big)
    if "all" not in coefs:  # (S, c, 3), in a reused work array (no fresh pages per call)
        out = work_array("interior_all", (qs.shape[1], win.shape[1]))
        coefs["all"] = np.matmul(qs.T, win, out=out).reshape(qs.shape[1], c, 3)
    a = coefs["all"]
    if bn is not None:  # Σ_d a[..., d]·bn[:, d], summed in the order d = 0, 1, 2
        t0 = np.multiply(a[:, :, 0], bn[:, 0], out=work_array("interior_b0", a.shape[:2]))
        t1 = np.multiply(a[:, :, 1], bn[:, 1], out=work_array("interior_b1", a.shape[:2]))
        t0 += t1
        t0 += np.multiply(a[:, :, 2], bn[:, 2], out=t1)
        a = t0
    a = a.reshape(a.shape[0], -1)
    mean_sq = np.einsum("sc,sc->s", a, a) / c
    mean_cross = np.einsum("sc,sc->s", a[:-1], a[1:]) / c  # (column s, column s + 1)
    direct_sq = None
    if tables["direct_at"].size:  # reference on a wider window: directly
        if "direct" not in coefs:
            diff = np.empty((len(tables["direct"]), c, MAX_DERIV + 1, 3))  # (D, c, J+1, 3)
            for i, (m, p, mr) in enumerate(tables["direct"]):
                np.subtract(_centred_fit(win, m, p, dt), _centred_fit(win, mr, p + 2, dt), out=diff[i])
            coefs["direct"] = diff
        diff = coefs["direct"]
        if bn is None:  # Σ_d diff², added in the order d = 0, 1, 2 (what the sum over d does)
            sq3 = diff * diff
            s = sq3[..., 0] + sq3[..., 1]
            s += sq3[..., 2]
        else:
            s = np.einsum("icjd,cd->icj", diff, bn)
            s *= s
        direct_sq = np.mean(s, axis=1)
    return mean_sq, mean_cross, direct_sq


def _interior_sq_general(t: np.ndarray, x: np.ndarray, centres: np.ndarray,
                         tables: dict[str, np.ndarray], bn: np.ndarray | None,
                         fits: dict[int, np.ndarray]) -> np.ndarray:
    """:func:`_interior_sq` for non-uniform timestamps: per-window fits against the real times,
    every degree of a half-width from one recurrence (:func:`local_fit.fits_by_degree`, cached
    in ``fits`` by half-width; compiled when the fits of all half-widths together reach
    :data:`~signature.estimation.local_fit_kernels.MIN_WORK`, :func:`local_fit_kernels.compile_for`)."""
    ms, ps, mrs = tables["m"], tables["p"], tables["mr"]
    degs = {int(m): int(max(ps[ms == m].max(initial=0), (ps[mrs == m] + 2).max(initial=0)))
            for m in np.unique(np.concatenate([ms, mrs])) if int(m) not in fits}
    compiled = compile_for(sum(fit_work(centres, m, deg) for m, deg in degs.items()))
    for m, deg in degs.items():
        fits[m] = fits_by_degree(t, x, centres, m, deg, MAX_DERIV, compiled)
    sq = np.empty((ms.size, MAX_DERIV + 1))
    for i, (m, p, mr) in enumerate(zip(ms, ps, mrs, strict=True)):
        diff = fits[int(m)][int(p)] - fits[int(mr)][int(p) + 2]
        if bn is not None:
            diff = np.einsum("cjd,cd->cj", diff, bn)[:, :, None]
        sq[i] = np.mean(np.sum(diff**2, axis=2), axis=0)
    return sq


def rounding_could_flip(sq: np.ndarray, scores: tuple[np.ndarray, ...], tables: dict[str, np.ndarray],
                        dt: float, amplitude: float, cols: slice, compiled: bool = False) -> bool:
    """Whether two measurements of the squared differences ``sq`` (K, J') that differ by rounding
    alone (numpy's and the compiled kernel's, summed in other orders) could make
    :func:`ortho.first_best` choose differently from any of the MSE-based ``scores`` (each (K, J')
    and proportional to the MSE per element; J' the orders ``cols``).

    The rounding of one centre's difference is about ``tables['rounding']``·Δt^−j·``amplitude``
    (the largest |x| of the windows; the measured differences reach 0.3 of it, 2.36 of its 8 eps
    units, on 326 passes: bench/results/short_kernel.md part 5), of its square 2·√sq·δ + δ²; relative
    to the MSE that can be much more where the bias estimate cancels against its noise part (a
    noisy small window). Only values within 1e-6 of the running minimum of the earlier
    candidates can be chosen or move the choice: their pairs are checked against the scan's
    threshold with their own rounding (:func:`ortho.near_tie_within`); every other value must be
    within :data:`FAR_RTOL` (so that it stays out of reach). True on noise-free data (σ̂ at
    rounding level), where the MSEs are rounding noise themselves. ``compiled``: the same check by
    :func:`window_interior_kernel.rounding_flip_kernel` (one compiled pass; True wherever this
    one is, :data:`~window_interior_kernel.ROUNDING_SLACK`), for callers that run compiled anyway."""
    per_dt = dt ** -np.arange(MAX_DERIV + 1, dtype=np.float64)[cols]
    if compiled:
        c = np.ascontiguousarray
        s0 = c(scores[0])
        return bool(rounding_flip_kernel.compiled()(
            c(sq), tables["rounding"], cols.indices(MAX_DERIV + 1)[0], per_dt * amplitude, s0,
            c(scores[1]) if len(scores) > 1 else s0, len(scores), FAR_RTOL, 1.0 + 10.0 * FAR_RTOL,
            float(np.log1p(-TIE_RTOL)), 1e-10))
    d = tables["rounding"][:, cols] * (per_dt * amplitude)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(np.isfinite(sq), (2.0 * np.sqrt(sq) * d + d * d) / scores[0], 0.0)
    if not np.all(rel <= FAR_RTOL):
        return True
    for v in scores:
        finite = np.where(np.isnan(v), np.inf, v)
        before = np.full_like(finite, np.inf)
        before[1:] = np.minimum.accumulate(finite, axis=0)[:-1]
        reach = finite <= before * (1.0 + 10.0 * FAR_RTOL)
        if near_tie_within(np.where(reach, v, np.nan), np.where(reach, rel, 0.0)):
            return True
    return False


def _interior_mse(sq: np.ndarray, tables: dict[str, np.ndarray], dt: float,
                  s2: float) -> np.ndarray:
    """(K, J+1) estimated MSE: bias² = mean square difference − its noise part (≥ 0) plus the
    noise part s2·‖w‖² (s2 = (number of error axes)·σ²)."""
    per_dt = dt ** (-2.0 * np.arange(MAX_DERIV + 1))[None, :]
    bias2 = sq - s2 * tables["nd"] * per_dt
    return np.maximum(bias2, 0.0) + s2 * tables["nw"] * per_dt
