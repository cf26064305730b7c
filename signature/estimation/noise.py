"""Position-noise level, sample spacing, and the polyfit window chosen from them.

σ_p is estimated robustly from finite differences (SIGNATURE_MATH.md §3): for white noise of
standard deviation σ per coordinate the k-th difference has standard deviation σ·√C(2k, k)
(√6 for k = 2); the median of the squared length of the 3-vector of unit-gain differences,
divided by the median of χ²₃ (2.366), estimates σ² rotation-invariantly. On a smooth, densely
sampled curve second differences also carry the curve's own curvature (κ·h²), which would read
as noise; higher differences suppress it by further factors of (κh)². :func:`noise_sigma`
therefore computes the estimates for k = 2..10 and takes the lowest order within 5 % of their
minimum (the minimum itself is biased low), unless an order is given.

The window rule (:func:`choose_windows`) picks, per derivative order, the local-fit window and
degree of least estimated mean squared error: the noise part is exact (σ² times the fit's noise
gain), the squared bias is measured on the data against a fit of two degrees higher.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.polyfit import MAX_DERIV, fit_at, is_uniform, uniform_weights

MAD_TO_SIGMA = 1.0 / 0.6745


def extent(xyz: np.ndarray) -> float:
    """Diagonal of the bounding box of the finite samples (L)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN input
        lo, hi = np.nanmin(xyz, axis=0), np.nanmax(xyz, axis=0)
    return float(np.linalg.norm(hi - lo)) if np.all(np.isfinite(lo)) else 0.0


PLATEAU_TOL = 1.05
""":func:`noise_sigma` takes the lowest difference order whose estimate is within this factor of
the smallest over the orders."""
LONG_INPUT = 5000
"""Above this many samples :func:`choose_windows` tries a geometric grid of half-widths > 12."""
MAX_NOISE_WINDOWS = 10_000
"""Noise estimates use at most this many (evenly spread) difference stencils."""


CHI2_3_MEDIAN = 2.3659738843753377
"""Median of the χ² distribution with 3 degrees of freedom (scipy.stats.chi2(3).median())."""


def _mad_sigma(e: np.ndarray) -> float:
    """Per-coordinate σ from unit-gain noise combinations e (n, 3), rotation-invariant.

    For isotropic white noise of per-coordinate standard deviation σ, |e|²/σ² follows χ²₃, so
    σ̂ = √(median |e|² / 2.366). Only the lengths |e| enter, so σ̂ does not change when the
    trajectory is rotated (a per-axis MAD does). The stencils annihilate constants, so no
    centring is needed.
    """
    if e.shape[0] < 3:
        return float("nan")
    r2 = np.einsum("ij,ij->i", e, e)
    return float(np.sqrt(np.median(r2) / CHI2_3_MEDIAN))


def _difference_stencils(t: np.ndarray | None, xyz: np.ndarray, k: int) -> np.ndarray:
    """(n−k, 3) k-th divided differences of consecutive samples, scaled to unit noise gain.

    With uniform times this is the k-th difference / √C(2k, k); with non-uniform times the
    divided-difference weights annihilate every polynomial of degree < k in the real time.
    """
    n = xyz.shape[0]
    if n <= k:
        return np.empty((0, 3))
    if n - k > MAX_NOISE_WINDOWS:
        starts = np.linspace(0, n - k - 1, MAX_NOISE_WINDOWS).round().astype(np.int64)
    else:
        starts = np.arange(n - k)
    idx = starts[:, None] + np.arange(k + 1)[None, :]
    xw = xyz[idx]  # (s, k+1, 3)
    if t is None:
        c = np.array([(-1.0) ** (k - j) * comb(k, j) for j in range(k + 1)])
        return np.einsum("j,sjd->sd", c, xw) / np.sqrt(comb(2 * k, k))
    tw = t[idx]
    u = (tw - tw[:, :1]) / np.maximum(tw[:, -1:] - tw[:, :1], 1e-300)
    dif = u[:, :, None] - u[:, None, :]
    dif[:, np.arange(k + 1), np.arange(k + 1)] = 1.0
    c = 1.0 / np.prod(dif, axis=2)  # (s, k+1) divided-difference weights
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    return np.einsum("sj,sjd->sd", c, xw)


def noise_sigma(xyz: np.ndarray, order: int | None = None, t: np.ndarray | None = None) -> float:
    """Robust per-coordinate position-noise standard deviation σ_p (L).

    Args:
        xyz: (N, 3) positions; stencils touching a NaN row are skipped.
        order: difference order k (2: second differences, the rotation-invariant form of
            MAD(second differences)/(0.6745·√6)); None takes the
            lowest k in 2..10 whose estimate is within 5 % of the smallest, so that the curve's
            own shape is not read as noise.
        t: (N,) sample times; when given and not uniform, divided differences in time are
            used (jittered timing would otherwise read as noise).
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    if t is not None:
        t = np.asarray(t, dtype=np.float64)
        if t.shape[0] != xyz.shape[0]:
            raise InputError(f"noise_sigma: {t.shape[0]} times for {xyz.shape[0]} positions")
        if is_uniform(t):
            t = None
    orders = range(2, 11) if order is None else (int(order),)
    est: list[float] = []
    for k in orders:
        if k < 1:
            raise InputError(f"noise difference order must be >= 1, got {k}")
        e = _difference_stencils(t, xyz, k)
        e = e[np.all(np.isfinite(e), axis=1)]
        s_k = _mad_sigma(e)
        if np.isfinite(s_k):
            est.append(s_k)
    if not est:
        raise InputError(f"too few valid samples to estimate the noise level (need {max(orders) + 3})")
    floor = min(est)
    # the lowest order on the noise plateau: the minimum itself is biased low (a minimum of
    # noisy estimates, -4 % at N = 150), the low orders are biased high by the curve's shape
    return next(s_k for s_k in est if s_k <= PLATEAU_TOL * floor)


def median_spacing(t: np.ndarray, xyz: np.ndarray) -> tuple[float, float]:
    """(median Δt in s, median chord length between consecutive valid samples in L)."""
    dt = float(np.median(np.diff(t)))
    ch = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    ch = ch[np.isfinite(ch)]
    return dt, float(np.median(ch)) if ch.size else float("nan")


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


def _windows_at(x: np.ndarray, centres: np.ndarray, m: int) -> np.ndarray:
    """(len(centres), 2m+1, 3) samples around each centre."""
    return x[centres[:, None] + np.arange(-m, m + 1)[None, :]]


@lru_cache(maxsize=2048)
def _edge_weights(me: int, pe: int, k: int) -> np.ndarray:
    """(J+1, k, L) weights (per unit half-width, divide by (me·Δt)^j) of derivative j at the first
    k samples as fit_columns computes them with edge fit (me, pe): rows of the shifted window
    for i < me, the centred me-window beyond; L = max(2me+1, k+me)."""
    w = uniform_weights(me, pe, MAX_DERIV).transpose(1, 0, 2)  # (J+1, offsets, taps)
    out = np.zeros((MAX_DERIV + 1, k, max(2 * me + 1, k + me)))
    r = min(k, me)
    out[:, :r, :2 * me + 1] = w[:, :r]
    for i in range(r, k):
        out[:, i, i - me:i + me + 1] = w[:, me]
    out.setflags(write=False)
    return out


EDGE_REF_EXTRA = 2
"""The measured edge rule's reference fit (degree p_e + 2) spans at least this many more samples
each side than the candidate, and at least 2(p_e + 2) + 1 in all."""


def _edge_choice(x: np.ndarray, dt: float, sigma: float, ms: tuple[int, ...],
                 cands: list[tuple[int, int]], noise_bound: bool = False,
                 cap_to_interior: bool = False) -> tuple[tuple, ...]:
    """Edge (m_e, p_e) per order by an MSE measured at the first and last m_j samples themselves:
    bias² against the same edge rule with degree + 2 (noise of the difference subtracted), noise
    3σ²‖w_i‖², averaged over the 2·m_j samples. (Uniform timestamps.) With ``noise_bound`` a
    third tuple tells per order whether the chosen fit's estimated bias² is at most its noise
    part, on average and at the end sample itself (where the bias estimate is trusted)."""
    n = x.shape[0]
    kmax = max(ms)
    ends = np.concatenate([x, x[::-1]], axis=1)  # (n, 6); reversal only flips odd-order signs
    best = [(float("inf"), m, 4, False) for m in ms]
    powers = np.arange(MAX_DERIV + 1)[:, None, None]
    kk = np.array(ms, dtype=np.float64)
    kidx = np.array(ms) - 1
    for me, pe in cands:
        mr = max(me + EDGE_REF_EXTRA, pe + 2)
        length = max(2 * mr + 1, kmax + mr)
        if length > n:
            continue
        we = np.zeros((MAX_DERIV + 1, kmax, length))
        wr = np.zeros_like(we)
        a, b = _edge_weights(me, pe, kmax), _edge_weights(mr, pe + 2, kmax)
        we[:, :, :a.shape[2]] = a / (me * dt) ** powers
        wr[:, :, :b.shape[2]] = b / (mr * dt) ** powers
        wd = we - wr
        diff = wd @ ends[:length]  # (J+1, k, 6): both ends, 3 coordinates
        sq = np.sum(diff**2, axis=2)
        rows = (np.arange(MAX_DERIV + 1), kidx)
        sq_k = np.cumsum(sq, axis=1)[rows] / (2 * kk)  # mean over the first k_j samples of each end
        nd_k = np.cumsum(np.sum(wd**2, axis=2), axis=1)[rows] / kk
        nw_k = np.cumsum(np.sum(we**2, axis=2), axis=1)[rows] / kk
        bias2 = np.maximum(sq_k - 3 * sigma**2 * nd_k, 0.0)
        mse = bias2 + 3 * sigma**2 * nw_k
        end_b2 = np.maximum(sq[:, 0] / 2 - 3 * sigma**2 * np.sum(wd[:, 0] ** 2, axis=1), 0.0)
        end_nw = np.sum(we[:, 0] ** 2, axis=1)
        if cap_to_interior:
            mse = np.where(me > kk, np.inf, mse)
        for j in range(MAX_DERIV + 1):
            if mse[j] < best[j][0] * (1 - 1e-9):
                best[j] = (float(mse[j]), me, pe, bool(bias2[j] <= 3 * sigma**2 * nw_k[j]
                                                       and end_b2[j] <= 3 * sigma**2 * end_nw[j]))
    if noise_bound:
        return tuple(b[1] for b in best), tuple(b[2] for b in best), tuple(b[3] for b in best)
    return tuple(b[1] for b in best), tuple(b[2] for b in best)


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
    if sigma is None:
        sigma = noise_sigma(xyz, t=t)
    if any(p < MAX_DERIV for p in degrees):
        raise InputError(f"polyfit degrees must be >= {MAX_DERIV}, got {degrees}")
    dt = float(np.median(np.diff(t)))
    mmax = min(40, max(3, (n - 1) // 4)) if max_half_width is None else int(max_half_width)
    mmax = max(1, min(mmax, (n - 1) // 2))
    ms_grid = list(range(1, mmax + 1)) if n <= LONG_INPUT else sorted(
        {m for m in range(1, mmax + 1) if m <= 12 or m == mmax}
                     | {round(12 * 1.1 ** k) for k in range(1, 40) if 12 * 1.1 ** k <= mmax})
    cands = [(m, p) for p in degrees for m in ms_grid if 2 * m >= p]
    cands = [(m, p) for m, p in cands if 2 * max(m, (p + 3) // 2) + 1 <= n]
    if not cands:
        raise InputError(f"no polyfit window of degree {min(degrees)} fits {n} samples")
    x = xyz - xyz[0]
    mref_max = max(max(m, (p + 3) // 2) for m, p in cands)
    lo, hi = mref_max, n - 1 - mref_max
    if hi < lo:  # short trajectory: centres where the candidate windows fit
        lo, hi = (n - 1) // 2, (n - 1) // 2
    centres = np.unique(np.linspace(lo, hi, min(max_centres, hi - lo + 1)).round().astype(int))
    powers = np.arange(MAX_DERIV + 1)
    uniform = is_uniform(t)
    cache: dict[tuple[int, int], np.ndarray] = {}
    win_cache: dict[int, np.ndarray] = {}

    def weights(m: int, p: int) -> np.ndarray:
        if (m, p) not in cache:
            cache[(m, p)] = uniform_weights(m, p, MAX_DERIV)[m] / (m * dt) ** powers[:, None]
        return cache[(m, p)]

    fit_cache: dict[tuple[int, int], np.ndarray] = {}

    def fits(m: int, p: int, mr: int = 0) -> np.ndarray:
        """(c, J+1, 3) centred fits (m, p) at the centres (cached; ``mr`` is unused)."""
        key = (m, p)
        if key not in fit_cache:
            if not uniform:
                fit_cache[key] = fit_at(t, x, centres, centres, m, p)
            else:
                if m not in win_cache:  # (2m+1, c·3): one matrix product per candidate
                    win = _windows_at(x, centres, m)
                    win_cache[m] = np.ascontiguousarray(win.transpose(1, 0, 2).reshape(2 * m + 1, -1))
                prod = weights(m, p) @ win_cache[m]  # (J+1, c·3)
                fit_cache[key] = prod.reshape(MAX_DERIV + 1, centres.size, 3).transpose(1, 0, 2)
        return fit_cache[key]

    def select(axes: list[np.ndarray | None] | None) -> tuple[tuple[int, ...], tuple[int, ...]]:
        s2 = np.full(MAX_DERIV + 1, 3.0 * float(sigma) ** 2)
        if axes is not None:
            for j, a in enumerate(axes):
                if a is not None:
                    s2[j] = a.shape[1] * float(sigma) ** 2
        best: list[tuple[float, int, int]] = [(float("inf"), 0, 0)] * (MAX_DERIV + 1)
        for m, p in cands:
            mr = max(m, (p + 3) // 2)
            w = weights(m, p)
            wr = weights(mr, p + 2)
            wpad = np.zeros_like(wr)
            wpad[:, mr - m:mr + m + 1] = w
            diff = fits(m, p, mr) - fits(mr, p + 2, mr)
            if axes is None:
                sq = np.einsum("cjd,cjd->cj", diff, diff)
            else:  # squared error in the subspace spanned by each order's axes (c, k, 3)
                sq = np.stack([np.einsum("cd,cd->c", diff[:, j], diff[:, j]) if a is None
                               else np.sum(np.einsum("cd,ckd->ck", diff[:, j], a) ** 2, axis=1)
                               for j, a in enumerate(axes)], axis=1)
            bias2 = np.mean(sq, axis=0) - s2 * np.sum((wpad - wr) ** 2, axis=1)
            mse = np.maximum(bias2, 0.0) + s2 * np.sum(w**2, axis=1)
            full = uniform_weights(m, p, MAX_DERIV)
            amp2 = np.sum(full[0] ** 2, axis=1) / np.sum(full[m] ** 2, axis=1)
            edge_mse = amp2 * mse  # end-point noise and bias grow alike (see docstring)
            for j in range(MAX_DERIV + 1):
                if mse[j] < best[j][0] * (1 - 1e-9):
                    best[j] = (float(mse[j]), m, p)
                if edge_mse[j] < edge_best[j][0] * (1 - 1e-9):
                    edge_best[j] = (float(edge_mse[j]), m, p)
        return tuple(b[1] for b in best), tuple(b[2] for b in best)

    edge_best: list[tuple[float, int, int]] = [(float("inf"), 0, 0)] * (MAX_DERIV + 1)
    ms, ps = select(None)
    edge_ms, edge_ps = tuple(b[1] for b in edge_best), tuple(b[2] for b in edge_best)
    if edge_rule not in ("split", "amplification", "measured"):
        raise InputError(f"edge_rule must be 'split', 'amplification' or 'measured', got {edge_rule!r}")
    curv_edge = (0, 0)
    if uniform and edge_rule == "measured":
        edge_ms, edge_ps = _edge_choice(x, dt, float(sigma), ms, cands)
    elif uniform and edge_rule == "split":
        meas_ms, meas_ps, ok = _edge_choice(x, dt, float(sigma), ms, cands, noise_bound=True,
                                              cap_to_interior=True)
        edge_ms = edge_ms[:3] + tuple(a if o else b for a, b, o in zip(meas_ms, edge_ms, ok, strict=True))[3:]
        edge_ps = edge_ps[:3] + tuple(a if o else b for a, b, o in zip(meas_ps, edge_ps, ok, strict=True))[3:]
        if ok[2] and (meas_ms[2], meas_ps[2]) != (edge_ms[2], edge_ps[2]):
            curv_edge = (meas_ms[2], meas_ps[2])
    tau_mp = (ms[3], ps[3])
    if project:
        d1 = fits(ms[1], ps[1])[:, 1]
        d2 = fits(ms[2], ps[2])[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            bn = np.cross(d1, d2)
            bn /= np.linalg.norm(bn, axis=1, keepdims=True)
        if np.all(np.isfinite(bn)):
            m3, p3 = select([None, None, None, bn[:, None], None])
            tau_mp = (m3[3], p3[3])
    return WindowChoice(ms, ps, float(sigma), tau_mp[0], tau_mp[1], edge_ms, edge_ps, curv_edge)
