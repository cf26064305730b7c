"""The measured edge half of the polyfit window rule (:func:`window_choice.choose_windows`,
uniform timestamps): the (m_e, p_e) per derivative order of least MSE measured on the first and
last samples themselves, where a fit is an extrapolation of its window's polynomial.

The edge fits of every degree 4..10 come from one orthonormal projection of the windows per
half-width (:func:`edge_sq_table`); the data-independent filter norms are cached per candidate
set (:func:`_edge_tables`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from trajsig.signature.estimation.ortho import MAX_DEGREE, first_best, near_tie, window_basis
from trajsig.signature.estimation.polyfit import MAX_DERIV
from trajsig.signature.estimation.window_edge_kernel import NDEG, edge_sq_compiled
from trajsig.signature.estimation.work_arrays import work_array

NOISE_FREE_RTOL = 1e-8
"""Below a noise level σ of this × the data's largest |x| (noise-free synthetic data: 1e-16 to
1.5e-9 on the test curves at 200–3000 samples, against ≥ 1e-6 with any added noise) the compiled
edge table is not used: there the MSEs are rounding-sized, so the compiled table's rounding can
move a choice by more than :func:`ortho.near_tie`'s margin sees (noise-free helices of 400 and 1000
samples chose other edge fits with it)."""

EDGE_REF_EXTRA = 2
"""The measured edge rule's reference fit (degree p_e + 2) spans at least this many more samples
each side than the candidate, and at least 2(p_e + 2) + 1 in all."""


def _edge_reference(me: int, pe: int) -> int:
    """Half-width of the degree-(p_e+2) reference fit of the measured edge rule's (m_e, p_e)."""
    return max(me + EDGE_REF_EXTRA, pe + 2)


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


EDGE_TABLE_SAMPLES = 40
"""The edge norms are built for at least this many first samples (the automatic cap on m of
``window_choice._candidates``) and sliced: every ``kmax`` up to it reads one cached table per
candidate, whatever the candidate set (which changes with the trajectory's length)."""


@lru_cache(maxsize=4096)
def _edge_cumulative(me: int, pe: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(J+1, k) cumulative sums over the first samples of ‖w_e‖² and ‖w_e − w_r‖²
    (:func:`_edge_norms`) of the edge fit (me, pe) and its reference; cached, read-only."""
    w2, d2 = _edge_norms(me, pe, _edge_reference(me, pe), k)
    out = np.cumsum(w2, axis=1), np.cumsum(d2, axis=1)
    for a in out:
        a.setflags(write=False)
    return out


@lru_cache(maxsize=64)
def _edge_tables(cands: tuple[tuple[int, int], ...], kmax: int) -> dict[str, np.ndarray]:
    """Data-independent parts of the measured edge MSE per candidate (per sample spacing: order j
    times Δt^(−2j)): cumulative over the first k samples of ‖w_e − w_ref‖² (``nd``) and ‖w_e‖²
    (``nw``), (K, J+1, kmax) (:func:`_edge_cumulative`); their values at the end sample
    (``end_nd``, ``end_nw``, (K, J+1)); the candidates' m_e, p_e and reference half-width m_r;
    ``blocks`` and ``rest`` the candidates as :func:`edge_sq_table` reads them (:func:`_edge_groups`)."""
    k = max(kmax, EDGE_TABLE_SAMPLES)
    rows = [_edge_cumulative(me, pe, k) for me, pe in cands]
    nw = np.stack([w for w, _ in rows])[:, :, :kmax]
    nd = np.stack([d for _, d in rows])[:, :, :kmax]
    out = {"nd": nd, "nw": nw, "end_nd": nd[:, :, 0].copy(), "end_nw": nw[:, :, 0].copy(),
           "m": np.array([m for m, _ in cands]), "p": np.array([p for _, p in cands]),
           "mr": np.array([_edge_reference(me, pe) for me, pe in cands], dtype=np.int64)}
    for v in out.values():
        v.setflags(write=False)
    out["blocks"], out["rest"] = _edge_groups(out["m"], out["p"], out["mr"])
    return out


def edge_sq_table(ends: np.ndarray, tab: dict[str, np.ndarray], kmax: int,
                  orders: tuple[int, ...] = tuple(range(MAX_DERIV + 1)),
                  compiled: bool = False) -> np.ndarray:
    """(K, J', kmax) squared differences (summed over the d columns of ``ends``) of each
    candidate's edge fit and its reference (:func:`edge_sq_numpy`), by numpy or, with
    ``compiled`` (:func:`window_choice.choose_windows` asks :func:`short_path.use_compiled`), by
    the compiled kernel (:func:`window_edge_kernel.edge_sq_compiled`, the same values to rounding)."""
    if compiled:
        return edge_sq_compiled(ends, tab, kmax, tuple(orders))
    return edge_sq_numpy(ends, tab, kmax, orders)


def edge_sq_numpy(ends: np.ndarray, tab: dict[str, np.ndarray], kmax: int,
                  orders: tuple[int, ...] = tuple(range(MAX_DERIV + 1))) -> np.ndarray:
    """(K, J', kmax) squared differences (summed over the d columns of ``ends``) of each
    candidate's edge fit and its reference, derivative orders ``orders`` (J'), at the first
    ``kmax`` samples of ``ends`` (n, d), per sample spacing; NaN where a degree exceeds its
    window's.

    Per half-width m (:func:`_edge_bases`): the fits of every degree 4..10 at the first ``kmax``
    samples (:func:`_edge_fits`, ~40 kB each at 200 samples), read by the candidates with m_e = m and by
    those whose reference has m_r = m. Runs of consecutive m_e with m_r = m_e + 2 and the same
    degrees (most candidates) take their differences in one slice per run of up to
    :data:`EDGE_BLOCK` half-widths (``tab['blocks']``); the others (small m_e) read theirs from
    one (half-width, degree) table of the half-widths they use (``tab['rest']``;
    :func:`_edge_groups`). No table of every half-width's fits is built or gathered from; the
    fits of a block's two lowest half-widths, which the next block down (or the rest) reads as
    its references, are copied from it instead of computed again (8 of 49 fits at 200 samples)."""
    used = np.unique(np.concatenate([tab["m"], tab["mr"]]))
    n, d = ends.shape
    nj = len(orders)
    bases = dict(zip(used.tolist(), _edge_bases(tuple(int(m) for m in used), kmax, tuple(orders)),
                     strict=True))
    width = 2 * int(used[-1]) + 1
    src = np.zeros((kmax + width - 1, d))
    src[:min(n, src.shape[0])] = ends[:src.shape[0]]  # rows past the end only meet zero filter taps
    win = work_array("edge_win", (width, kmax, d))  # reused: no fresh pages per call (work_arrays)
    np.copyto(win, sliding_window_view(src, width, axis=0)[:kmax].transpose(2, 0, 1))
    win = win.reshape(width, kmax * d)  # (offset, window·column)
    sq = np.empty((tab["m"].size, nj, kmax))
    ones = np.ones(d)
    # the two lowest half-widths of a block are the two highest (references) of the next block
    # down, or of the rest: their fits are kept and copied instead of computed twice
    carry = work_array("edge_carry", (2, NDEG, nj, kmax, d))
    carried: tuple[int, ...] = ()
    for m0, size, p0, p1, at in tab["blocks"]:
        f = work_array("edge_block", (size + 2, NDEG, nj, kmax, d))
        for k in range(size + 2):
            if m0 + k in carried:
                np.copyto(f[k], carry[carried.index(m0 + k)])
            else:
                _edge_fits(win, bases[m0 + k], m0 + k, kmax, d, nj, out=f[k])
        np.copyto(carry, f[:2])
        carried = (m0, m0 + 1)
        diff = f[:size, p0 - MAX_DERIV:p1 - MAX_DERIV + 1]
        diff -= f[2:, p0 - MAX_DERIV + 2:p1 - MAX_DERIV + 3]
        diff *= diff
        sq[at] = (diff.reshape(-1, d) @ ones).reshape(at.size, nj, kmax)
    at, rest_ms, row_e, row_r = tab["rest"]
    if at.size:  # the other candidates: one (half-width, degree) table of the few m they read
        fits = work_array("edge_rest", (len(rest_ms), NDEG, nj, kmax, d))
        for s, m in enumerate(rest_ms):
            if m in carried:
                np.copyto(fits[s], carry[carried.index(m)])
            else:
                _edge_fits(win, bases[m], m, kmax, d, nj, out=fits[s])
        fits = fits.reshape(len(rest_ms) * NDEG, -1)
        diff = np.take(fits, row_e, axis=0, out=work_array("edge_diff", (row_e.size, fits.shape[1])))
        diff -= np.take(fits, row_r, axis=0, out=work_array("edge_ref", (row_r.size, fits.shape[1])))
        diff *= diff
        sq[at] = (diff.reshape(-1, d) @ ones).reshape(at.size, nj, kmax)
    sq[tab["p"] + 2 > MAX_DEGREE] = np.nan
    return sq


def _edge_fits(win: np.ndarray, basis: tuple[np.ndarray, np.ndarray, np.ndarray], m: int, kmax: int,
               d: int, nj: int, out: np.ndarray) -> None:
    """Write into ``out`` (7, J', kmax, d) the fits of degrees 4..10 and orders J' of half-width
    ``m`` at the first ``kmax`` samples (:func:`edge_sq_table`'s ``win``, :func:`_edge_bases`'
    ``basis``): from the first window's orthonormal coefficients for i < m, from the window
    centred at i beyond."""
    qt, centre, shifted = basis
    r = min(m, kmax)
    block = win[:2 * m + 1]
    out[:, :, :r] = (shifted @ (qt @ block[:, :d])).reshape(NDEG, nj, r, d)
    if r < kmax:
        out[:, :, r:] = (centre @ block[:, :(kmax - r) * d]).reshape(NDEG, nj, kmax - r, d)


EDGE_BLOCK = 8
"""Largest run of half-widths whose candidates :func:`edge_sq_table` takes in one slice (the run's
fits, (EDGE_BLOCK + 2) × 40 kB at 40 samples and 3 orders, stay a few hundred kB)."""

Rest = tuple[np.ndarray, tuple[int, ...], np.ndarray, np.ndarray]
Block = tuple[int, int, int, int, np.ndarray]


def _edge_groups(ms: np.ndarray, ps: np.ndarray, mrs: np.ndarray
                 ) -> tuple[tuple[Block, ...], Rest]:
    """The candidates (m_e, p_e) of :func:`edge_sq_table`, in two kinds.

    Blocks: runs (descending, at most :data:`EDGE_BLOCK` long, at least 2) of consecutive m_e
    whose references have m_r = m_e + 2 and whose degrees are the same consecutive p0..p1:
    (first m_e, run length, p0, p1, candidate indices in (m_e, p_e) order). Rest: every other
    candidate, (candidate indices, the half-widths they read, in order, and each candidate's row
    of the fit and of its reference in the (half-width, degree 4..10) table of those)."""
    used = set(ms.tolist()) | set(mrs.tolist())
    keys = sorted({(int(a), int(b)) for a, b in zip(ms, mrs, strict=True)}, reverse=True)
    members = {key: np.flatnonzero((ms == key[0]) & (mrs == key[1])) for key in keys}
    single = {key for key in keys if sum(k[0] == key[0] for k in keys) == 1}

    def degrees(key: tuple[int, int]) -> tuple[int, ...] | None:
        """The consecutive degrees of a (m_e, m_e + 2) group, else None."""
        p = tuple(sorted(ps[members[key]].tolist()))
        regular = key[1] == key[0] + 2 and p == tuple(range(p[0], p[-1] + 1)) and p[-1] + 2 <= MAX_DEGREE
        return p if regular and key in single and key[0] + 1 in used else None

    runs: list[list[tuple[int, int]]] = []
    for key in keys:
        p = degrees(key)
        if p is None:
            continue
        last = runs[-1] if runs else None
        if last and last[-1][0] == key[0] + 1 and degrees(last[-1]) == p and len(last) < EDGE_BLOCK:
            last.append(key)
        else:
            runs.append([key])
    runs = [r for r in runs if len(r) >= 2]
    blocks = []
    for r in runs:
        p = degrees(r[0])
        at = np.concatenate([members[key][np.argsort(ps[members[key]], kind="stable")]
                             for key in reversed(r)])
        at.setflags(write=False)
        blocks.append((r[-1][0], len(r), p[0], p[-1], at))
    in_block = {key for r in runs for key in r}
    rest = [key for key in keys if key not in in_block]
    at = np.sort(np.concatenate([members[key] for key in rest])) if rest else np.zeros(0, np.int64)
    rest_ms = tuple(sorted({int(m) for m in np.concatenate([ms[at], mrs[at]])}))
    slot = {m: s for s, m in enumerate(rest_ms)}
    p = ps[at] - MAX_DERIV
    row_e = np.array([slot[int(m)] for m in ms[at]], dtype=np.int64) * NDEG + p
    row_r = np.array([slot[int(m)] for m in mrs[at]], dtype=np.int64) * NDEG + np.minimum(p + 2, NDEG - 1)
    for a in (at, row_e, row_r):
        a.setflags(write=False)
    return tuple(blocks), (at, rest_ms, row_e, row_r)


@lru_cache(maxsize=256)
def _edge_candidates(cands: tuple[tuple[int, int], ...], kmax: int, n: int) -> tuple[tuple[int, int], ...]:
    """The candidates of the measured edge rule whose reference window fits in ``n`` samples
    beside the first ``kmax`` ones (cached)."""
    refs = [_edge_reference(me, pe) for me, pe in cands]
    return tuple(c for c, mr in zip(cands, refs, strict=True) if max(2 * mr + 1, kmax + mr) <= n)


def _edge_scores(table: np.ndarray, tab: dict[str, np.ndarray], dt: float, sigma: float,
                 ms: tuple[int, ...], orders: tuple[int, ...], cap_to_interior: bool
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The measured edge rule's (K, J+1) MSE per candidate and derivative order (1/time^{2j},
    inf where ``cap_to_interior`` excludes a candidate, NaN for unmeasured orders) and whether
    each fit is within its noise bound, from :func:`edge_sq_table`'s ``table`` (K, J', kmax) of
    the measured ``orders`` (J')."""
    per_dt = dt ** (-2.0 * np.arange(MAX_DERIV + 1))
    o = list(orders)
    scaled = table * per_dt[o, None]  # (K, J', kmax); the unmeasured orders stay NaN below
    kk = np.array(ms, dtype=np.float64)
    sq_k = np.full((table.shape[0], MAX_DERIV + 1), np.nan)
    sq_k[:, o] = np.cumsum(scaled, axis=2)[:, np.arange(len(o)), np.array(ms)[o] - 1]
    sq_k /= 2 * kk
    end_sq = np.full((table.shape[0], MAX_DERIV + 1), np.nan)
    end_sq[:, o] = scaled[:, :, 0]
    per_dt = per_dt[None, :]
    rows = (slice(None), np.arange(MAX_DERIV + 1), np.array(ms) - 1)
    s2 = 3 * sigma**2
    bias2 = np.maximum(sq_k - s2 * tab["nd"][rows] / kk * per_dt, 0.0)
    nw_k = tab["nw"][rows] / kk * per_dt
    mse = bias2 + s2 * nw_k
    end_b2 = np.maximum(end_sq / 2 - s2 * tab["end_nd"] * per_dt, 0.0)
    within = (bias2 <= s2 * nw_k) & (end_b2 <= s2 * tab["end_nw"] * per_dt)
    if cap_to_interior:
        mse = np.where(tab["m"][:, None] > kk[None, :], np.inf, mse)
    return mse, within


def _edge_choice(x: np.ndarray, dt: float, sigma: float, ms: tuple[int, ...],
                 cands: tuple[tuple[int, int], ...], noise_bound: bool = False,
                 cap_to_interior: bool = False,
                 orders: tuple[int, ...] = tuple(range(MAX_DERIV + 1)),
                 compiled: bool = False) -> tuple[tuple, ...]:
    """Edge (m_e, p_e) per order by an MSE measured at the first and last m_j samples themselves:
    bias² against the same edge rule with degree + 2 (noise of the difference subtracted), noise
    3σ²‖w_i‖², averaged over the 2·m_j samples. (Uniform timestamps.) With ``noise_bound`` a
    third tuple tells per order whether the chosen fit's estimated bias² is at most its noise
    part, on average and at the end sample itself (where the bias estimate is trusted). Only
    the derivative ``orders`` are measured; the others get (m_j, 4) (and False). ``compiled``:
    the table by the compiled kernel (:func:`edge_sq_table`), except on noise-free data
    (:data:`NOISE_FREE_RTOL`)."""
    n = x.shape[0]
    kmax = max(ms)
    use = _edge_candidates(tuple(cands), kmax, n)
    if not use:
        return (tuple(ms), (4,) * len(ms), (False,) * len(ms)) if noise_bound else (tuple(ms), (4,) * len(ms))
    tab = _edge_tables(use, kmax)
    if compiled and sigma < NOISE_FREE_RTOL * float(np.max(np.abs(x))):
        compiled = False  # noise-free data: the choice is rounding-sized, numpy decides
    ends = np.concatenate([x, x[::-1]], axis=1)  # (n, 6); reversal only flips odd-order signs
    table = edge_sq_table(ends, tab, kmax, orders, compiled=compiled)
    mse, within = _edge_scores(table, tab, dt, sigma, ms, orders, cap_to_interior)
    if near_tie(mse):  # the numpy table decides where the compiled one's rounding could flip a choice
        exact = edge_sq_numpy(ends, tab, kmax, orders)
        if not np.array_equal(exact, table, equal_nan=True):
            mse, within = _edge_scores(exact, tab, dt, sigma, ms, orders, cap_to_interior)
    idx = first_best(mse)
    me_j = tuple(int(tab["m"][i]) if i >= 0 else m for i, m in zip(idx, ms, strict=True))
    pe_j = tuple(int(tab["p"][i]) if i >= 0 else 4 for i in idx)
    if noise_bound:
        return me_j, pe_j, tuple(bool(within[i, j]) if i >= 0 else False for j, i in enumerate(idx))
    return me_j, pe_j


def _split_edges(x: np.ndarray, dt: float, sigma: float, ms: tuple[int, ...],
                 cands: tuple[tuple[int, int], ...], edge_ms: tuple[int, ...],
                 edge_ps: tuple[int, ...], compiled: bool = False
                 ) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, int]]:
    """The 'split' edge rule: orders 0–2 from the amplification rule, 3–4 from the measured one
    where its fit is within its noise bound; the measured order-2 choice as ``curvature_edge``
    (``compiled``: the measured table by its kernel, :func:`edge_sq_table`)."""
    meas_ms, meas_ps, ok = _edge_choice(x, dt, sigma, ms, cands, noise_bound=True,
                                        cap_to_interior=True, orders=(2, 3, 4), compiled=compiled)
    new_ms = edge_ms[:3] + tuple(a if o else b for a, b, o in zip(meas_ms, edge_ms, ok, strict=True))[3:]
    new_ps = edge_ps[:3] + tuple(a if o else b for a, b, o in zip(meas_ps, edge_ps, ok, strict=True))[3:]
    curv_edge = (0, 0)
    if ok[2] and (meas_ms[2], meas_ps[2]) != (new_ms[2], new_ps[2]):
        curv_edge = (meas_ms[2], meas_ps[2])
    return new_ms, new_ps, curv_edge
