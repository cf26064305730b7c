"""The polyfit window rule (:func:`choose_windows`): per derivative order, the window of least MSE.

Per derivative order the local-fit window and degree of least estimated mean squared error: the
noise part is exact (σ² times the fit's noise gain), the squared bias is measured on the data
against a fit of two degrees higher. The interior measurement is :mod:`.window_interior`, the
measured edge rule :mod:`.window_edge`; this module picks the candidates and centres and
combines the two.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation.noise_level import finite_median, noise_sigma
from trajsig.signature.estimation.ortho import first_best, first_best_kernel, near_tie_kernel, windows
from trajsig.signature.estimation.polyfit import MAX_DERIV, is_uniform
from trajsig.signature.estimation.window_edge import _edge_choice, _split_edges
from trajsig.signature.estimation.window_edge_kernel import EDGE_KERNELS
from trajsig.signature.estimation.window_interior import (
    _centred_fit,
    _interior_mse,
    _interior_sq,
    _interior_sq_general,
    _interior_tables,
    _reference,
    rounding_could_flip,
)
from trajsig.signature.estimation.window_interior_kernel import INTERIOR_KERNELS
from trajsig.signature.estimation.work_arrays import work_array

LONG_INPUT = 5000
"""Above this many samples :func:`choose_windows` tries a geometric grid of half-widths > 12."""
SHORT_KERNELS = EDGE_KERNELS + INTERIOR_KERNELS + (first_best_kernel, near_tie_kernel)
"""The compiled kernels of a uniform-time window choice (the measured edge table, the interior
measurement and its rounding check, the candidate scan and the edge table's tie check), chosen
together once per call by :func:`short_path.use_compiled`."""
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
    start = time.perf_counter()
    dt = finite_median(np.diff(t))
    cands = _candidates(n, tuple(degrees), max_half_width)
    centres = _centres(n, cands, max_centres)
    x = xyz - xyz[0]
    uniform = is_uniform(t)
    compiled = uniform and short_path.use_compiled(SHORT_KERNELS, n)
    tables = _interior_tables(cands)
    fit_cache: dict[int, np.ndarray] = {}
    coefs: dict[str, object] = {}
    big = _widest(cands)
    # the window samples in a reused work array (no fresh pages per call, work_arrays)
    win = windows(x, centres, big, work_array("choice_windows", (2 * big + 1, centres.size, 3))
                  ) if uniform else None
    amplitude = float(np.max(np.abs(x))) if compiled else 0.0

    def interior_mse(bn: np.ndarray | None, s2: float, used: slice) -> np.ndarray:
        """(K, J') the MSE columns ``used``: from the compiled statistics unless their rounding
        or a choice near a tie could make a choice differ from numpy's."""
        if not uniform:
            sq = _interior_sq_general(t, x, centres, tables, bn, fit_cache)
            return _interior_mse(sq, tables, dt, s2)[:, used]
        sq = _interior_sq(x, centres, tables, dt, bn, win, coefs, compiled)
        out = _interior_mse(sq, tables, dt, s2)[:, used]
        scores = (out, tables["amp2"] * out) if bn is None else (out,)  # what first_best reads
        if compiled and rounding_could_flip(sq[:, used], scores, tables, dt, amplitude, used, True):
            out = _interior_mse(_interior_sq(x, centres, tables, dt, bn, win, coefs), tables, dt, s2)[:, used]
        return out

    mse = interior_mse(None, 3.0 * sigma**2, slice(None))
    ms, ps = _pick(first_best(mse, compiled), cands)
    edge_ms, edge_ps = _pick(first_best(tables["amp2"] * mse, compiled), cands)
    curv_edge = (0, 0)
    if uniform and edge_rule == "measured":
        edge_ms, edge_ps = _edge_choice(x, dt, sigma, ms, cands, compiled=compiled)
    elif uniform and edge_rule == "split":
        edge_ms, edge_ps, curv_edge = _split_edges(x, dt, sigma, ms, cands, edge_ms, edge_ps, compiled)
    tau_mp = (ms[3], ps[3])
    if project:
        bn = _binormals(t, x, centres, dt, win, (ms[1], ps[1]), (ms[2], ps[2]), fit_cache)
        if bn is not None:
            m3, p3 = _pick(first_best(interior_mse(bn, sigma**2, slice(3, 4)), compiled), cands)
            tau_mp = (m3[0], p3[0])
    if uniform and not compiled:  # what the compiled kernels would have saved of this call
        short_path.charge(time.perf_counter() - start, n)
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
def _widest(cands: tuple[tuple[int, int], ...]) -> int:
    """The largest half-width of the candidates and of their interior references (cached)."""
    return max(max(_reference(m, p) for m, p in cands), *(m for m, _ in cands))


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
