"""The polyfit window rule (:func:`choose_windows`): per derivative order, the window of least MSE.

Per derivative order the local-fit window and degree of least estimated mean squared error: the
noise part is exact (σ² times the fit's noise gain), the squared bias is measured on the data
against a fit of two degrees higher.

Speed (uniform timestamps): the degree-p and degree-(p+2) fits of one window differ by the
window's orthonormal-polynomial terms p+1 and p+2 (:mod:`signature.estimation.ortho`), so one
projection of the data per half-width measures the bias of every candidate degree, and the
edge rule's fits of all degrees come from the same projections; the data-independent filter
norms are cached per candidate set. Non-uniform timestamps fit every candidate window against
the real times, every degree of a half-width from one recurrence
(:func:`local_fit.fits_by_degree`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.local_fit import compile_for, fits_by_degree
from trajsig.signature.estimation.local_fit_kernels import work as fit_work
from trajsig.signature.estimation.noise_level import finite_median, noise_sigma
from trajsig.signature.estimation.ortho import MAX_DEGREE, first_best, window_basis, windows
from trajsig.signature.estimation.polyfit import MAX_DERIV, is_uniform, uniform_weights

LONG_INPUT = 5000
"""Above this many samples :func:`choose_windows` tries a geometric grid of half-widths > 12."""


@dataclass(frozen=True)
class WindowChoice:
    """Half-widths m_j and degrees p_j for derivatives j = 0..4, and the noise level used."""

    half_widths: tuple[int, ...]
    degrees: tuple[int, ...]
    sigma: float
    tau_half_width: int = 0
    """Window of the separate r''' estimate used for τ (0: use ``half_widths[3]``)."""
    tau_degree: int = 0
    edge_half_widths: tuple[int, ...] = ()
    """(m, p) per order for the first and last samples, where the fit is an extrapolation."""
    edge_degrees: tuple[int, ...] = ()
    curvature_edge: tuple[int, int] = (0, 0)
    """(m, p) of the r'' fit used for κ and τ (not the frame) at the edge samples; (0, 0): use
    ``edge_half_widths[2]``/``edge_degrees[2]``."""


EDGE_REF_EXTRA = 2
"""The measured edge rule's reference fit (degree p_e + 2) spans at least this many more samples
each side than the candidate, and at least 2(p_e + 2) + 1 in all."""


def _reference(m: int, p: int) -> int:
    """Half-width of the degree-(p+2) reference fit of the interior bias estimate of (m, p)."""
    return max(m, (p + 3) // 2)


def _edge_reference(me: int, pe: int) -> int:
    """Half-width of the degree-(p_e+2) reference fit of the measured edge rule's (m_e, p_e)."""
    return max(me + EDGE_REF_EXTRA, pe + 2)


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
    out = {"nw": nw, "nd": nd, "amp2": amp2, "m": ms, "p": ps, "mr": mrs,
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
                 bn: np.ndarray | None, win: np.ndarray, coefs: dict) -> np.ndarray:
    """(K, J+1) mean over the centres of |D(m,p) − D(m_ref,p+2)|² per candidate and order, the
    order-3 difference projected on the binormal ``bn`` (c, 3) when given (uniform Δt).

    With m_ref = m the difference is the two orthonormal-basis terms l = p+1, p+2, so its mean
    square is g·S·g with S the 2×2 mean Gram matrix of those two coefficients over the centres:
    one matrix product projects the windows onto every half-width's basis at once
    (:func:`_stacked_bases`), and each candidate reads its two coefficients' mean squares and
    mean product (their weights cached in ``tables``); the few candidates with m_ref > m are
    computed directly. ``win``: :func:`ortho.windows` of the centres; ``coefs`` caches the
    projections (and the direct differences) for the second pass."""
    c = centres.size
    big = (win.shape[0] - 1) // 2
    qs = _stacked_bases(tables["terms"], big)
    if "all" not in coefs:
        coefs["all"] = (qs.T @ win).reshape(qs.shape[1], c, 3)  # (S, c, 3)
    a = coefs["all"]
    if bn is not None:
        a = a[:, :, 0] * bn[:, 0] + a[:, :, 1] * bn[:, 1] + a[:, :, 2] * bn[:, 2]
    a = a.reshape(a.shape[0], -1)
    mean_sq = np.einsum("sc,sc->s", a, a) / c
    mean_cross = np.einsum("sc,sc->s", a[:-1], a[1:]) / c  # (column s, column s + 1)
    sq = np.empty((tables["m"].size, MAX_DERIV + 1))
    col = tables["term_col"]
    sq[tables["same_at"]] = (tables["g11"] * mean_sq[col][:, None] + tables["g12"] * mean_cross[col][:, None]
                             + tables["g22"] * mean_sq[col + 1][:, None]) / (tables["m_same"] * dt) ** (
                                 2 * np.arange(MAX_DERIV + 1))
    direct = tables["direct_at"]
    if direct.size:  # reference on a wider window: directly
        if "direct" not in coefs:
            coefs["direct"] = np.stack([  # (D, c, J+1, 3)
                _centred_fit(win, m, p, dt) - _centred_fit(win, mr, p + 2, dt)
                for m, p, mr in tables["direct"]])
        diff = coefs["direct"]
        if bn is not None:
            diff = np.einsum("icjd,cd->icj", diff, bn)[..., None]
        sq[direct] = np.mean(np.sum(diff**2, axis=3), axis=1)
    return sq


def _interior_sq_general(t: np.ndarray, x: np.ndarray, centres: np.ndarray,
                         tables: dict[str, np.ndarray], bn: np.ndarray | None,
                         fits: dict[int, np.ndarray]) -> np.ndarray:
    """:func:`_interior_sq` for non-uniform timestamps: per-window fits against the real times,
    every degree of a half-width from one recurrence (:func:`local_fit.fits_by_degree`, cached
    in ``fits`` by half-width; compiled when the fits of all half-widths together reach
    :data:`~signature.estimation.local_fit_kernels.MIN_WORK`, :func:`local_fit.compile_for`)."""
    ms, ps, mrs = tables["m"], tables["p"], tables["mr"]
    degs = {int(m): int(max(ps[ms == m].max(initial=0), (ps[mrs == m] + 2).max(initial=0)))
            for m in np.unique(np.concatenate([ms, mrs])) if int(m) not in fits}
    compile_for(sum(fit_work(centres, m, deg) for m, deg in degs.items()))
    for m, deg in degs.items():
        fits[m] = fits_by_degree(t, x, centres, m, deg, MAX_DERIV)
    sq = np.empty((ms.size, MAX_DERIV + 1))
    for i, (m, p, mr) in enumerate(zip(ms, ps, mrs, strict=True)):
        diff = fits[int(m)][int(p)] - fits[int(mr)][int(p) + 2]
        if bn is not None:
            diff = np.einsum("cjd,cd->cj", diff, bn)[:, :, None]
        sq[i] = np.mean(np.sum(diff**2, axis=2), axis=0)
    return sq


def _interior_mse(sq: np.ndarray, tables: dict[str, np.ndarray], dt: float,
                  s2: float) -> np.ndarray:
    """(K, J+1) estimated MSE: bias² = mean square difference − its noise part (≥ 0) plus the
    noise part s2·‖w‖² (s2 = (number of error axes)·σ²)."""
    per_dt = dt ** (-2.0 * np.arange(MAX_DERIV + 1))[None, :]
    bias2 = sq - s2 * tables["nd"] * per_dt
    return np.maximum(bias2, 0.0) + s2 * tables["nw"] * per_dt


NDEG = MAX_DEGREE - MAX_DERIV + 1
"""Degrees 4..10 of the edge-fit tables (index 0 is degree 4 = MAX_DERIV)."""


def _degree_rows(rows: np.ndarray, deg: int) -> np.ndarray:
    """(..., 7, J', L+1) the basis-derivative rows (..., J', deg+1) for each degree p = 4..10: zero
    for l > p, NaN for a degree above the window's ``deg``."""
    degrees = np.arange(MAX_DERIV, MAX_DEGREE + 1)
    out = np.zeros((*rows.shape[:-2], NDEG, rows.shape[-2], MAX_DEGREE + 1))
    mask = np.arange(deg + 1)[None, :] <= degrees[:, None]  # (7, deg+1)
    out[..., :deg + 1] = rows[..., None, :, :] * mask[:, None, :]
    out[..., degrees > deg, :, :] = np.nan
    return out


@lru_cache(maxsize=16)
def _edge_bases(used: tuple[int, ...], kmax: int, orders: tuple[int, ...]
                ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Data-independent tables of :func:`edge_sq_table` per half-width m of ``used``, derivative
    orders ``orders`` (J'), degrees p = 4..10 (:func:`_degree_rows`), per sample spacing (order j
    ÷ m^j): ``qt`` (L+1, 2m+1) the window's orthonormal basis polynomials as rows (L = its
    degree); ``centre`` (7·J', 2m+1) the centred fits' filters (derivatives of the basis at the
    window centre times qt: the fit at samples i ≥ m, from the window centred there); ``shifted``
    (7·J'·r, L+1) the basis derivatives at the samples i < r = min(m, kmax) (degree, order,
    sample), from the first window. Cached; read-only."""
    js = np.array(orders)
    out = []
    for m in used:
        basis = window_basis(m)
        deg = basis.degree
        per_m = float(m) ** js[:, None]
        qt = np.ascontiguousarray(basis.q.T)
        centre = _degree_rows(basis.centre[js] / per_m, deg).reshape(-1, MAX_DEGREE + 1)[:, :deg + 1] @ qt
        r = min(m, kmax)
        rows = (basis.rows[:r, js] / per_m).transpose(1, 0, 2).reshape(-1, deg + 1)  # (J'·r, L+1)
        shifted = _degree_rows(rows, deg).reshape(-1, MAX_DEGREE + 1)[:, :deg + 1]
        for a in (qt, centre, shifted):
            a.setflags(write=False)
        out.append((qt, centre, np.ascontiguousarray(shifted)))
    return out


def _edge_norms(me: int, pe: int, mr: int, kmax: int) -> tuple[np.ndarray, np.ndarray]:
    """(J+1, kmax) ‖w_e‖² and ‖w_e − w_r‖² (per sample spacing: order j times Δt^(−2j)) at the
    first ``kmax`` samples, w_e the edge fit (me, pe) and w_r its reference (mr, pe + 2): the
    shifted first window's rows for i < m, the centred window beyond, as fit_columns computes them.

    In the orthonormal bases of the two windows (:func:`ortho.window_basis`) w = r·Qᵀ with r the
    derivative row of the basis at the sample, so ‖w‖² = ‖r‖² and ⟨w_e, w_r⟩ = r_e·(Q_eᵀ Q_r)·r_r,
    the Gram matrix taken at the offset of the edge window's first sample in the reference's
    (0 up to i = me, then i − me, at most mr − me)."""
    be, br = window_basis(me), window_basis(mr)
    i = np.arange(kmax)
    per_m = np.arange(MAX_DERIV + 1)[None, :, None]
    re = be.rows[np.minimum(i, me), :, :pe + 1] / float(me) ** per_m  # (kmax, J+1, pe+1)
    rr = br.rows[np.minimum(i, mr), :, :pe + 3] / float(mr) ** per_m
    off = np.maximum(i - me, 0) - np.maximum(i - mr, 0)  # every value 0..max(off) occurs
    qe = be.q[:, :pe + 1].T
    gram = np.stack([qe @ br.q[o:o + 2 * me + 1, :pe + 3] for o in range(int(off.max()) + 1)])
    cross = np.sum((re @ gram[off]) * rr, axis=2)  # (kmax, J+1)
    nw = np.sum(re**2, axis=2)
    nd = np.maximum(nw + np.sum(rr**2, axis=2) - 2.0 * cross, 0.0)
    return nw.T, nd.T


@lru_cache(maxsize=64)
def _edge_tables(cands: tuple[tuple[int, int], ...], kmax: int) -> dict[str, np.ndarray]:
    """Data-independent parts of the measured edge MSE per candidate (per sample spacing: order j
    times Δt^(−2j)): cumulative over the first k samples of ‖w_e − w_ref‖² (``nd``) and ‖w_e‖²
    (``nw``), (K, J+1, kmax) (:func:`_edge_norms`); their values at the end sample (``end_nd``,
    ``end_nw``, (K, J+1)); the candidates' m_e, p_e and reference half-width m_r."""
    k = len(cands)
    nd, nw = np.empty((k, MAX_DERIV + 1, kmax)), np.empty((k, MAX_DERIV + 1, kmax))
    mrs = [_edge_reference(me, pe) for me, pe in cands]
    for c, ((me, pe), mr) in enumerate(zip(cands, mrs, strict=True)):
        w2, d2 = _edge_norms(me, pe, mr, kmax)
        nw[c], nd[c] = np.cumsum(w2, axis=1), np.cumsum(d2, axis=1)
    out = {"nd": nd, "nw": nw, "end_nd": nd[:, :, 0].copy(), "end_nw": nw[:, :, 0].copy(),
           "m": np.array([m for m, _ in cands]), "p": np.array([p for _, p in cands]),
           "mr": np.array(mrs, dtype=np.int64)}
    for v in out.values():
        v.setflags(write=False)
    return out


def edge_sq_table(ends: np.ndarray, tab: dict[str, np.ndarray], kmax: int,
                  orders: tuple[int, ...] = tuple(range(MAX_DERIV + 1))) -> np.ndarray:
    """(K, J', kmax) squared differences (summed over the d columns of ``ends``) of each
    candidate's edge fit and its reference, derivative orders ``orders`` (J'), at the first
    ``kmax`` samples of ``ends`` (n, d), per sample spacing; NaN where a degree exceeds its
    window's.

    Per half-width m (:func:`_edge_bases`): the samples i ≥ m take their fits of every degree
    4..10 from the window centred there, one filter product over the windows (offset-major, so
    each m reads a block of rows); the samples i < m from the first window's orthonormal
    coefficients. Both land in one (half-width, degree) table whose rows the candidates and their
    references read."""
    used = np.unique(np.concatenate([tab["m"], tab["mr"]]))
    slot = np.zeros(int(used.max()) + 1, dtype=np.int64)
    slot[used] = np.arange(used.size)
    n, d = ends.shape
    nj = len(orders)
    bases = _edge_bases(tuple(int(m) for m in used), kmax, tuple(orders))
    width = 2 * int(used[-1]) + 1
    src = np.zeros((kmax + width - 1, d))
    src[:min(n, src.shape[0])] = ends[:src.shape[0]]  # rows past the end only meet zero filter taps
    win = np.ascontiguousarray(sliding_window_view(src, width, axis=0)[:kmax].transpose(2, 0, 1))
    win = win.reshape(width, kmax * d)  # (offset, window·column)
    fits = np.empty((used.size, NDEG, nj, kmax, d))  # fit of degree 4..10 at sample i
    for s, (m, (qt, centre, shifted)) in enumerate(zip(used.tolist(), bases, strict=True)):
        r = min(m, kmax)
        block = win[:2 * m + 1]
        fits[s, :, :, :r] = (shifted @ (qt @ block[:, :d])).reshape(NDEG, nj, r, d)
        if r < kmax:
            fits[s, :, :, r:] = (centre @ block[:, :(kmax - r) * d]).reshape(NDEG, nj, kmax - r, d)
    fits = fits.reshape(used.size * NDEG, -1)
    p = tab["p"] - MAX_DERIV
    ok = tab["p"] + 2 <= MAX_DEGREE
    diff = fits[slot[tab["m"]] * NDEG + p]
    diff -= fits[slot[tab["mr"]] * NDEG + np.minimum(p + 2, NDEG - 1)]
    diff *= diff
    sq = (diff.reshape(-1, d) @ np.ones(d)).reshape(p.size, nj, kmax)
    sq[~ok] = np.nan
    return sq


@lru_cache(maxsize=256)
def _edge_candidates(cands: tuple[tuple[int, int], ...], kmax: int, n: int) -> tuple[tuple[int, int], ...]:
    """The candidates of the measured edge rule whose reference window fits in ``n`` samples
    beside the first ``kmax`` ones (cached)."""
    refs = [_edge_reference(me, pe) for me, pe in cands]
    return tuple(c for c, mr in zip(cands, refs, strict=True) if max(2 * mr + 1, kmax + mr) <= n)


def _edge_choice(x: np.ndarray, dt: float, sigma: float, ms: tuple[int, ...],
                 cands: tuple[tuple[int, int], ...], noise_bound: bool = False,
                 cap_to_interior: bool = False,
                 orders: tuple[int, ...] = tuple(range(MAX_DERIV + 1))) -> tuple[tuple, ...]:
    """Edge (m_e, p_e) per order by an MSE measured at the first and last m_j samples themselves:
    bias² against the same edge rule with degree + 2 (noise of the difference subtracted), noise
    3σ²‖w_i‖², averaged over the 2·m_j samples. (Uniform timestamps.) With ``noise_bound`` a
    third tuple tells per order whether the chosen fit's estimated bias² is at most its noise
    part, on average and at the end sample itself (where the bias estimate is trusted). Only
    the derivative ``orders`` are measured; the others get (m_j, 4) (and False)."""
    n = x.shape[0]
    kmax = max(ms)
    use = _edge_candidates(tuple(cands), kmax, n)
    if not use:
        return (tuple(ms), (4,) * len(ms), (False,) * len(ms)) if noise_bound else (tuple(ms), (4,) * len(ms))
    tab = _edge_tables(use, kmax)
    ends = np.concatenate([x, x[::-1]], axis=1)  # (n, 6); reversal only flips odd-order signs
    per_dt = dt ** (-2.0 * np.arange(MAX_DERIV + 1))
    sq = np.full((len(use), MAX_DERIV + 1, kmax), np.nan)  # (K, J+1, kmax)
    sq[:, list(orders)] = edge_sq_table(ends, tab, kmax, orders) * per_dt[list(orders), None]
    per_dt = per_dt[None, :]
    kk = np.array(ms, dtype=np.float64)
    rows = (slice(None), np.arange(MAX_DERIV + 1), np.array(ms) - 1)
    s2 = 3 * sigma**2
    sq_k = np.cumsum(sq, axis=2)[rows] / (2 * kk)
    bias2 = np.maximum(sq_k - s2 * tab["nd"][rows] / kk * per_dt, 0.0)
    nw_k = tab["nw"][rows] / kk * per_dt
    mse = bias2 + s2 * nw_k
    end_b2 = np.maximum(sq[:, :, 0] / 2 - s2 * tab["end_nd"] * per_dt, 0.0)
    within = (bias2 <= s2 * nw_k) & (end_b2 <= s2 * tab["end_nw"] * per_dt)
    if cap_to_interior:
        mse = np.where(tab["m"][:, None] > kk[None, :], np.inf, mse)
    idx = first_best(mse)
    me_j = tuple(int(tab["m"][i]) if i >= 0 else m for i, m in zip(idx, ms, strict=True))
    pe_j = tuple(int(tab["p"][i]) if i >= 0 else 4 for i in idx)
    if noise_bound:
        return me_j, pe_j, tuple(bool(within[i, j]) if i >= 0 else False for j, i in enumerate(idx))
    return me_j, pe_j


def choose_windows(t: np.ndarray, xyz: np.ndarray, sigma: float | None = None,
                   degrees: tuple[int, ...] = (4, 5, 6, 7, 8), max_half_width: int | None = None,
                   max_centres: int = 500, project: bool = True,
                   edge_rule: str = "split") -> WindowChoice:
    """Pick (m_j, p_j) per derivative order j minimising an estimate of its mean squared error.

    For each candidate (m, p) the squared bias of the j-th derivative is estimated from the
    data as mean |D(m,p) − D(m', p+2)|² − 3σ²‖w − w'‖² (the reference fit of degree p + 2 has
    a bias of higher order, and the noise part of the difference is known exactly); the noise
    part of the error is 3σ²‖w‖². With ``project`` a second pass chooses a separate window for
    the r''' that τ uses, measuring its error only along the binormal B of the first pass's
    fits (τ = B·r'''/(κ|r'|³) sees nothing else; noise part σ²‖w‖²): ``tau_half_width``,
    ``tau_degree``. The first and last m_j samples are extrapolations of their window's
    polynomial (high degrees amplify noise 20-60× at the end point). ``edge_half_widths``/
    ``edge_degrees`` minimise a²·MSE with the end-point amplification a = ‖w_end‖/‖w_centre‖
    of that (m, p) (``edge_rule='amplification'``, the default), or, with
    ``edge_rule='measured'`` and uniform timestamps, the MSE measured on the edge samples
    themselves (:func:`_edge_choice`; under noise better on 6 of 8 test curves, but
    it averages over the edge samples and can give a worse end-point frame on clean, coarse
    data: 3.9e-2 vs 2.9e-4 on a 100-sample trefoil, from its r'' fit). ``edge_rule='split'``
    (the default; uniform timestamps, else as 'amplification') takes orders 0–2 from the
    amplification rule and orders 3–4 from the measured one, and returns the measured order-2
    choice as ``curvature_edge`` for the κ/τ of the edge samples only (the frame keeps the
    amplification fit): edge-sample τ errors under noise drop 2–5× on most curves (bench
    numbers in the report of that change). Fits are evaluated at up to
    ``max_centres`` interior samples (uniform-spacing weights of the median Δt when the
    timestamps are uniform, per-window fits otherwise).

    Args:
        t: (N,) times, s; xyz: (N, 3) finite positions, L.
        sigma: position-noise σ_p (L); estimated with :func:`noise_sigma` when None.
        degrees: candidate polynomial degrees (each ≥ 4).
        edge_rule: ``split``, ``amplification`` or ``measured`` (see above).
        max_half_width: cap on m (default min(40, (N−1)//4)); candidates are every m up to the cap;
            above :data:`LONG_INPUT` samples every m ≤ 12, then a 10 % geometric grid and the cap.
    """
    t = np.asarray(t, dtype=np.float64)
    xyz = np.asarray(xyz, dtype=np.float64)
    n = t.shape[0]
    if n < 7:
        raise InputError(f"need at least 7 samples to choose a polyfit window, got {n}")
    if not np.all(np.isfinite(xyz)):
        raise InputError("window choice needs finite positions (fill or split gaps first)")
    if edge_rule not in ("split", "amplification", "measured"):
        raise InputError(f"edge_rule must be 'split', 'amplification' or 'measured', got {edge_rule!r}")
    if sigma is None:
        sigma = noise_sigma(xyz, t=t)
    if any(p < MAX_DERIV for p in degrees):
        raise InputError(f"polyfit degrees must be >= {MAX_DERIV}, got {degrees}")
    sigma = float(sigma)
    dt = finite_median(np.diff(t))
    cands = _candidates(n, tuple(degrees), max_half_width)
    centres = _centres(n, cands, max_centres)
    x = xyz - xyz[0]
    uniform = is_uniform(t)
    tables = _interior_tables(cands)
    fit_cache: dict[int, np.ndarray] = {}
    coefs: dict[int, np.ndarray] = {}
    big = max(int(tables["mr"].max()), *(m for m, _ in cands))
    win = windows(x, centres, big) if uniform else None

    def interior_sq(bn: np.ndarray | None) -> np.ndarray:
        if uniform:
            return _interior_sq(x, centres, tables, dt, bn, win, coefs)
        return _interior_sq_general(t, x, centres, tables, bn, fit_cache)

    mse = _interior_mse(interior_sq(None), tables, dt, 3.0 * sigma**2)
    ms, ps = _pick(first_best(mse), cands)
    edge_ms, edge_ps = _pick(first_best(tables["amp2"] * mse), cands)
    curv_edge = (0, 0)
    if uniform and edge_rule == "measured":
        edge_ms, edge_ps = _edge_choice(x, dt, sigma, ms, cands)
    elif uniform and edge_rule == "split":
        edge_ms, edge_ps, curv_edge = _split_edges(x, dt, sigma, ms, cands, edge_ms, edge_ps)
    tau_mp = (ms[3], ps[3])
    if project:
        bn = _binormals(t, x, centres, dt, win, (ms[1], ps[1]), (ms[2], ps[2]), fit_cache)
        if bn is not None:
            mse3 = _interior_mse(interior_sq(bn), tables, dt, sigma**2)[:, 3:4]
            m3, p3 = _pick(first_best(mse3), cands)
            tau_mp = (m3[0], p3[0])
    return WindowChoice(ms, ps, sigma, tau_mp[0], tau_mp[1], edge_ms, edge_ps, curv_edge)


@lru_cache(maxsize=256)
def _candidates(n: int, degrees: tuple[int, ...],
                max_half_width: int | None) -> tuple[tuple[int, int], ...]:
    """The candidate (m, p) of :func:`choose_windows`, in the order ties are broken."""
    mmax = min(40, max(3, (n - 1) // 4)) if max_half_width is None else int(max_half_width)
    mmax = max(1, min(mmax, (n - 1) // 2))
    ms_grid = list(range(1, mmax + 1)) if n <= LONG_INPUT else sorted(
        {m for m in range(1, mmax + 1) if m <= 12 or m == mmax}
        | {round(12 * 1.1 ** k) for k in range(1, 40) if 12 * 1.1 ** k <= mmax})
    cands = [(m, p) for p in degrees for m in ms_grid if 2 * m >= p]
    cands = [(m, p) for m, p in cands if 2 * _reference(m, p) + 1 <= n]
    if not cands:
        raise InputError(f"no polyfit window of degree {min(degrees)} fits {n} samples")
    return tuple(cands)


@lru_cache(maxsize=256)
def _centres(n: int, cands: tuple[tuple[int, int], ...], max_centres: int) -> np.ndarray:
    """Up to ``max_centres`` evenly spread samples where every candidate's reference window fits
    (cached; read-only)."""
    mref_max = max(_reference(m, p) for m, p in cands)
    lo, hi = mref_max, n - 1 - mref_max
    if hi < lo:  # short trajectory: centres where the candidate windows fit
        lo, hi = (n - 1) // 2, (n - 1) // 2
    out = np.unique(np.linspace(lo, hi, min(max_centres, hi - lo + 1)).round().astype(np.int64))
    out.setflags(write=False)
    return out


def _pick(idx: np.ndarray, cands: tuple[tuple[int, int], ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(m per order, p per order) of the chosen candidate indices ((0, 0) where none was)."""
    chosen = [cands[i] if i >= 0 else (0, 0) for i in idx]
    return tuple(c[0] for c in chosen), tuple(c[1] for c in chosen)


def _split_edges(x: np.ndarray, dt: float, sigma: float, ms: tuple[int, ...],
                 cands: tuple[tuple[int, int], ...], edge_ms: tuple[int, ...],
                 edge_ps: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, int]]:
    """The 'split' edge rule: orders 0–2 from the amplification rule, 3–4 from the measured one
    where its fit is within its noise bound; the measured order-2 choice as ``curvature_edge``."""
    meas_ms, meas_ps, ok = _edge_choice(x, dt, sigma, ms, cands, noise_bound=True,
                                        cap_to_interior=True, orders=(2, 3, 4))
    new_ms = edge_ms[:3] + tuple(a if o else b for a, b, o in zip(meas_ms, edge_ms, ok, strict=True))[3:]
    new_ps = edge_ps[:3] + tuple(a if o else b for a, b, o in zip(meas_ps, edge_ps, ok, strict=True))[3:]
    curv_edge = (0, 0)
    if ok[2] and (meas_ms[2], meas_ps[2]) != (new_ms[2], new_ps[2]):
        curv_edge = (meas_ms[2], meas_ps[2])
    return new_ms, new_ps, curv_edge


def _binormals(t: np.ndarray, x: np.ndarray, centres: np.ndarray, dt: float,
               win: np.ndarray | None, mp1: tuple[int, int], mp2: tuple[int, int],
               fits: dict[int, np.ndarray]) -> np.ndarray | None:
    """(c, 3) unit binormals r′×r″ of the chosen first- and second-derivative fits at the centres
    (from ``win`` = :func:`ortho.windows` with uniform Δt, else the per-window fits ``fits`` of
    :func:`_interior_sq_general`); None if undefined at any centre."""
    if win is not None:
        d1 = _centred_fit(win, *mp1, dt)[:, 1]
        d2 = _centred_fit(win, *mp2, dt)[:, 2]
    else:
        d1 = fits[mp1[0]][mp1[1]][:, 1]
        d2 = fits[mp2[0]][mp2[1]][:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        bn = np.cross(d1, d2)
        bn /= np.linalg.norm(bn, axis=1, keepdims=True)
    return bn if np.all(np.isfinite(bn)) else None
