"""Position-noise level σ_p from finite differences, the point cloud's extent, and sample spacing.

σ_p is estimated robustly from finite differences (docs/estimation.md, Degeneracies): for white noise of
standard deviation σ per coordinate the k-th difference has standard deviation σ·√C(2k, k)
(√6 for k = 2); the median of the squared length of the 3-vector of unit-gain differences,
divided by the median of χ²₃ (2.366), estimates σ² rotation-invariantly. On a smooth, densely
sampled curve second differences also carry the curve's own curvature (κ·h²), which would read
as noise; higher differences suppress it by further factors of (κh)². :func:`noise_sigma`
therefore computes the estimates for k = 2..10 and takes the lowest order within 5 % of their
minimum (the minimum itself is biased low), unless an order is given.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Sequence
from math import comb

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.polyfit import is_uniform

MAD_TO_SIGMA = 1.0 / 0.6745


def extent(xyz: np.ndarray) -> float:
    """Diagonal of the bounding box of the finite samples (L)."""
    coords = np.ascontiguousarray(np.asarray(xyz, dtype=np.float64).T)  # reductions along rows
    lo, hi = coords.min(axis=1), coords.max(axis=1)
    if np.isnan(lo).any() or np.isnan(hi).any():  # NaN samples: the slower NaN-skipping pass
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN input
            lo, hi = np.nanmin(coords, axis=1), np.nanmax(coords, axis=1)
    return float(np.linalg.norm(hi - lo)) if np.all(np.isfinite(lo)) else 0.0


PLATEAU_TOL = 1.05
""":func:`noise_sigma` takes the lowest difference order whose estimate is within this factor of
the smallest over the orders."""
MAX_NOISE_WINDOWS = 10_000
"""Noise estimates use at most this many (evenly spread) difference stencils."""
FINITE_BOUND = 1e300
"""Positions all finite and below this in magnitude give finite uniform-time stencils of every
order (:func:`noise_sigma` then skips the per-order finiteness filter)."""


def finite_median(a: np.ndarray) -> float:
    """np.median of a 1-D array of finite values, by one partition (the same value: the middle
    element, or the mean (a + b) / 2 of the two middle ones; without np.median's checks and
    copies, which dominate for the short arrays of a gesture). NaN for an empty array."""
    a = np.asarray(a, dtype=np.float64).ravel()
    n = a.size
    if n == 0:
        return float("nan")
    k = n // 2
    if n % 2:
        return float(np.partition(a, k)[k])
    part = np.partition(a, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2.0)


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
    return float(np.sqrt(finite_median(r2) / CHI2_3_MEDIAN))


def _difference_stencils(t: np.ndarray | None, xyz: np.ndarray, k: int) -> np.ndarray:
    """(n−k, 3) k-th divided differences of consecutive samples, scaled to unit noise gain.

    With uniform times this is the k-th difference / √C(2k, k); with non-uniform times the
    divided-difference weights annihilate every polynomial of degree < k in the real time.
    """
    n = xyz.shape[0]
    if n <= k:
        return np.empty((0, 3))
    if t is None and n - k <= MAX_NOISE_WINDOWS:  # every stencil: repeated differences
        return np.diff(xyz, n=k, axis=0) / np.sqrt(comb(2 * k, k))
    if n - k > MAX_NOISE_WINDOWS:
        starts = np.linspace(0, n - k - 1, MAX_NOISE_WINDOWS).round().astype(np.int64)
    else:
        starts = np.arange(n - k)
    if t is None:
        idx = starts[:, None] + np.arange(k + 1)[None, :]
        c = np.array([(-1.0) ** (k - j) * comb(k, j) for j in range(k + 1)])
        return np.einsum("j,sjd->sd", c, xyz[idx]) / np.sqrt(comb(2 * k, k))
    return _divided_differences(t, xyz, starts, k)


def _divided_differences(t: np.ndarray, xyz: np.ndarray, starts: np.ndarray, k: int) -> np.ndarray:
    """(s, 3) unit-gain k-th divided differences in time of the stencils of k+1 consecutive
    samples starting at ``starts`` (s,): weights 1/Π_{l≠j}(u_j − u_l) on u = (t − t_first)/span
    (every polynomial of degree < k annihilated), normalised to unit norm.

    Rows of one stencil point at a time (samples contiguous): the products over l for every j at
    once (the factor of l = j is 1, exact), the sum over the points coordinate-major (1-D gathers). The same
    IEEE operations in the same order as the gathered (s, k+1, 3) form this replaced: the norm's
    einsum runs on the point-contiguous (Fortran) layout that form had (its summation order
    depends on the layout), and the weighted sum adds the points in order (what einsum did there),
    so σ̂ keeps its bits (tests/signature/test_noise_level.py)."""
    tw = t[starts[None, :] + np.arange(k + 1)[:, None]]  # (k+1, s)
    u = (tw - tw[0]) / np.maximum(tw[-1] - tw[0], 1e-300)
    c = np.ones_like(u)
    d = np.empty_like(u)
    for ell in range(k + 1):  # c[j] = Π_{l≠j} (u_j − u_l), in l order
        np.subtract(u, u[ell], out=d)
        d[ell] = 1.0
        c *= d
    np.divide(1.0, c, out=c)
    cf = np.asfortranarray(c)
    c /= np.sqrt(np.einsum("js,js->s", cf, cf))
    out = np.empty((3, starts.size))
    term = np.empty(starts.size)
    for col, row in enumerate(np.ascontiguousarray(xyz.T)):  # 1-D gathers into reused buffers
        np.multiply(c[0], row[starts], out=out[col])
        for j in range(1, k + 1):
            np.multiply(c[j], row[starts + j], out=term)
            out[col] += term
    return np.ascontiguousarray(out.T)


def _stencils_by_order(t: np.ndarray | None, xyz: np.ndarray, orders: Sequence[int]) -> Iterator[np.ndarray]:
    """:func:`_difference_stencils` of each order in ``orders`` (ascending), in turn.

    With uniform times and every stencil used, the k-th differences are the first differences of
    the (k−1)-th (what ``np.diff(n=k)`` computes, so the same bits), one pass per order instead of
    k; otherwise each order is computed on its own."""
    prev, prev_k = xyz, 0
    for k in orders:
        if k < 1:
            raise InputError(f"noise difference order must be >= 1, got {k}")
        n = xyz.shape[0]
        if t is not None or n - k > MAX_NOISE_WINDOWS or n <= k or k < prev_k:
            yield _difference_stencils(t, xyz, k)
            continue
        prev = np.diff(prev, n=k - prev_k, axis=0)
        prev_k = k
        yield prev / np.sqrt(comb(2 * k, k))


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
    # uniform times: finite positions below 1e300 have finite differences of every order here
    # (|k-th| ≤ 2^k·max), so no stencil needs the finiteness filter (one check instead of one per
    # order); divided differences of repeated times are not finite, so those keep it
    all_finite = (t is None and bool(np.isfinite(xyz).all())
                  and float(np.max(np.abs(xyz), initial=0.0)) < FINITE_BOUND)
    est: list[float] = []
    for e in _stencils_by_order(t, xyz, orders):
        if not all_finite and not np.isfinite(e).all():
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
    dt = finite_median(np.diff(t))
    ch = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    ch = ch[np.isfinite(ch)]
    return dt, finite_median(ch)
