"""Local polynomial (Savitzky–Golay-type) derivatives and the Frenet invariants they give.

Each coordinate is fitted by least squares with a polynomial of degree ``p`` over the 2m+1
samples around sample i, against the real timestamps (u = (t_j − t_i)/h, h the window's
half-width in seconds), in a Legendre basis for conditioning (docs/estimation.md, polyfit). The first
and last m samples use the nearest full window (shifted, same degree) evaluated off-centre; they
are extrapolation-prone and the caller flags them ``edge``.

Uniform (to rounding) timestamps use constant weights and a blocked Toeplitz matrix product
(:func:`correlate_columns`); non-uniform ones fit every window by its orthonormal polynomials
(:mod:`signature.estimation.local_fit`). Memory is linear in N.

Units: t in s, positions in L; the j-th derivative in L/s^j; κ, τ in 1/L; κ_s, τ_s in 1/L².
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import as_strided, sliding_window_view
from numpy.polynomial import legendre as L
from trajsig.signature.errors import InputError
from trajsig.signature.estimation import local_fit, local_fit_cross
from trajsig.signature.estimation.ortho import legendre_derivatives

MAX_DERIV = 4
UNIFORM_RTOL = 1e-6
"""Timestamps whose spacing deviates from the mean by less than this (relative) are uniform."""
_BLOCK = 32768
_UNIFORM_BLOCK = 512
"""Rows per matrix product in the uniform path (the strided rows copied by BLAS stay in cache)."""


def _basis_derivs(u0: np.ndarray, degree: int, max_deriv: int) -> np.ndarray:
    """(len(u0), max_deriv+1, degree+1): d^j/du^j of the Legendre polynomials P_l at u0."""
    u0 = np.atleast_1d(np.asarray(u0, dtype=np.float64))
    vander = L.legvander(u0, degree)  # (n, p+1)
    return np.einsum("nk,jkl->njl", vander, legendre_derivatives(degree, max_deriv))


@lru_cache(maxsize=4096)
def uniform_weights(half_width: int, degree: int, max_deriv: int = MAX_DERIV) -> np.ndarray:
    """Weights for uniform spacing, (m+1+m... ) = (2m+1 offsets, max_deriv+1, 2m+1 taps).

    ``W[e, j, k]`` gives the j-th derivative (in units of the window half-width, i.e. to be
    divided by (m·Δt)^j) at sample offset e − m from the window centre, from the window's
    samples k = 0..2m. Row e = m is the centred (interior) filter; the others serve the edges.
    """
    m = half_width
    u = np.arange(-m, m + 1, dtype=np.float64) / m
    phi = _basis_derivs(u, degree, 0)[:, 0, :]  # (w, p+1)
    pinv = np.linalg.pinv(phi)  # (p+1, w)
    d = _basis_derivs(u, degree, max_deriv)  # (w offsets, J+1, p+1)
    w = np.einsum("ejl,lk->ejk", d, pinv)
    w.setflags(write=False)
    return w


def is_uniform(t: np.ndarray, rtol: float = UNIFORM_RTOL) -> bool:
    """True when every sample spacing equals the mean spacing to relative tolerance ``rtol``
    (a NaN spacing is not uniform)."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 3:
        return True
    mean = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    dev = max(steps.max() - mean, mean - steps.min())  # NaN if a step is NaN
    return bool(dev / mean <= rtol)


def _as_per_deriv(value: int | Sequence[int], jmax: int, name: str) -> tuple[int, ...]:
    if isinstance(value, (int, np.integer)):
        return (int(value),) * (jmax + 1)
    vals = tuple(int(v) for v in value)
    if len(vals) != jmax + 1:
        raise InputError(f"polyfit {name} needs one value per derivative 0..{jmax}, got {len(vals)}")
    return vals


def _check(n: int, half_width: int, degree: int) -> None:
    if degree < MAX_DERIV:
        raise InputError(f"polyfit degree must be >= {MAX_DERIV} (τ_s needs 4th derivatives), got {degree}")
    if half_width < 1 or 2 * half_width + 1 < degree + 1:
        raise InputError(
            f"polyfit window 2m+1 = {2 * half_width + 1} is too short for degree {degree}"
        )
    if 2 * half_width + 1 > n:
        raise InputError(f"polyfit window 2m+1 = {2 * half_width + 1} exceeds the {n} samples")


def fit_derivatives(t: np.ndarray, xyz: np.ndarray, half_width: int | Sequence[int],
                    degree: int | Sequence[int], max_deriv: int = MAX_DERIV) -> np.ndarray:
    """Local-polynomial position and derivatives at every sample.

    Args:
        t: (N,) strictly increasing times, s.
        xyz: (N, 3) finite positions, L.
        half_width: m, the window has 2m+1 samples; or one m per derivative 0..max_deriv.
        degree: polynomial degree p (≥ 4, ≤ 2m); or one p per derivative.

    Returns:
        (N, max_deriv+1, 3): position and derivatives 1..max_deriv at each sample (L/s^j).
    """
    ms = _as_per_deriv(half_width, max_deriv, "half_width")
    ps = _as_per_deriv(degree, max_deriv, "degree")
    return fit_columns(t, xyz, [(m, p, j) for j, (m, p) in enumerate(zip(ms, ps, strict=True))])


Spec = tuple[int, ...]
"""(m, p, j) or (m, p, j, m_e, p_e): j-th derivative of the degree-p fit over 2m+1 samples, and
optionally a different (m_e, p_e) for the samples closer than m to either end."""


def _edge_of(spec: Spec) -> tuple[int, int]:
    return (int(spec[3]), int(spec[4])) if len(spec) >= 5 else (int(spec[0]), int(spec[1]))


def fit_columns(t: np.ndarray, xyz: np.ndarray, specs: Sequence[Spec]) -> np.ndarray:
    """Several local-fit derivative estimates in one pass; column k follows ``specs[k]``
    (:data:`Spec`); returns (N, K, 3), a transposed view of a (K, 3, N) array (each coordinate
    of each column contiguous in time, as :func:`invariants` and the standard errors read them)."""
    t = np.asarray(t, dtype=np.float64)
    xyz = np.asarray(xyz, dtype=np.float64)
    n = t.shape[0]
    if xyz.shape != (n, 3):
        raise InputError(f"positions must have shape ({n}, 3), got {xyz.shape}")
    for spec in specs:
        m, p, j = spec[:3]
        _check(n, m, p)
        _check(n, *_edge_of(spec))
        if not 0 <= j <= MAX_DERIV:
            raise InputError(f"derivative order must be in 0..{MAX_DERIV}, got {j}")
    if not np.all(np.isfinite(xyz)):
        raise InputError("polyfit needs finite positions (fill or split gaps first)")
    origin = xyz[0].copy()
    x = xyz - origin  # local origin against rounding
    out = np.empty((len(specs), 3, n)).transpose(2, 0, 1)  # (N, K, 3) view; each coordinate contiguous
    if is_uniform(t):
        _fit_uniform(t, x, specs, out)
    else:
        _fit_nonuniform(t, x, specs, out)
        for k, spec in enumerate(specs):
            m, j = int(spec[0]), int(spec[2])
            me, pe = _edge_of(spec)
            if (me, pe) == (m, int(spec[1])):
                continue
            at = np.concatenate([np.arange(min(m, n)), np.arange(max(n - m, m), n)])
            centres = np.clip(at, me, n - 1 - me)
            out[at, k, :] = fit_at(t, x, centres, at, me, pe, j)[:, j, :]
    for k, spec in enumerate(specs):
        if spec[2] == 0:
            out[:, k, :] += origin
    return out


def span(specs: Sequence[Spec]) -> int:
    """R: every column's window for sample i lies in the 2R+1 samples starting at
    clip(i − R, 0, N − 2R − 1)."""
    return max(max(int(s[0]), _edge_of(s)[0]) for s in specs)


def uniform_rows(specs: tuple[Spec, ...], n: int, at: np.ndarray,
                 big: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`linear_weights.column_weights` of uniform times on an ``n``-sample trajectory, unscaled: rows
    of :func:`uniform_weights` of each column's main fit (m, p) and of its edge fit
    (m_e, p_e), (b, K, 2R+1) each (zero where the other one applies); divide them by
    (m·Δt)^j and (m_e·Δt)^j and add. ``big``: R, at least :func:`span` of ``specs`` (default)."""
    big = span(specs) if big is None else big
    width = 2 * big + 1
    start = np.clip(at - big, 0, n - width)
    main, edge = np.zeros((at.size, len(specs), width)), np.zeros((at.size, len(specs), width))
    rows = np.arange(at.size)
    lo, hi = at, n - 1 - at
    near = np.minimum(lo, hi)
    for k, spec in enumerate(specs):
        m, p, j = spec[:3]
        me, pe = _edge_of(spec)
        wk = uniform_weights(m, p, MAX_DERIV)[:, j, :]
        we = uniform_weights(me, pe, MAX_DERIV)[:, j, :]
        wle = 2 * me + 1
        a_lo = lo < min(m, me)
        a_hi = ~a_lo & (hi < min(m, me))
        cen_e = ~a_lo & ~a_hi & (near < m)
        cen = ~a_lo & ~a_hi & ~cen_e
        for mask, s0, wrows, dest in (
            (a_lo, np.zeros_like(at), we[np.minimum(lo, wle - 1)], edge),
            (a_hi, np.full_like(at, n - wle), we[np.clip(wle - 1 - hi, 0, wle - 1)], edge),
            (cen_e, at - me, np.broadcast_to(we[me], (at.size, wle)), edge),
            (cen, at - m, np.broadcast_to(wk[m], (at.size, 2 * m + 1)), main),
        ):
            if not mask.any():
                continue
            off = (s0 - start)[mask]
            cols = off[:, None] + np.arange(wrows.shape[1])[None, :]
            dest[rows[mask][:, None], k, cols] = wrows[mask]
    return main, edge


@lru_cache(maxsize=1024)
def _uniform_column_table(spec: Spec, big: int) -> tuple[np.ndarray, np.ndarray]:
    """(2R+1, 2R+1) main and edge rows of :func:`uniform_table` of one column ``spec`` in a table
    of span R = ``big``: the columns of a table do not depend on each other, and a column recurs in
    many tables (the chosen windows differ per trajectory). Cached (at most 1024 columns: up to
    ~115 kB each at the automatic cap; 400 helices of 30-400 samples keep ~1000); read-only."""
    n0 = 2 * big + 2
    main, edge = uniform_rows((spec,), n0, np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)]), big)
    out = main[:, 0], edge[:, 0]
    for a in out:
        a.setflags(write=False)
    return out


@lru_cache(maxsize=64)
def uniform_table(specs: tuple[Spec, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The unscaled weights of :func:`uniform_rows` that serve every uniform trajectory of more
    than 2R+1 samples (R = :func:`span`): 2R+1 rows, for the first R samples, one interior
    sample and the last R (relative to each row's window start, :func:`linear_weights.column_weights`),
    column by column (:func:`_uniform_column_table`). Cached; read-only."""
    big = span(specs)
    cols = [_uniform_column_table(tuple(int(v) for v in spec), big) for spec in specs]
    out = np.stack([c[0] for c in cols], axis=1), np.stack([c[1] for c in cols], axis=1)
    for a in out:
        a.setflags(write=False)
    return out


def uniform_column_weights(specs: tuple[Spec, ...], n: int, dt: float, at: np.ndarray) -> np.ndarray:
    """(b, K, 2R+1) weights (1/s^j) of the columns ``specs`` at samples ``at`` of an n-sample
    trajectory with uniform spacing ``dt`` (s), each relative to its window start
    clip(at − R, 0, n − 2R − 1) (:func:`linear_weights.column_weights`). Rows come from the cached
    :func:`uniform_table` (every interior sample has the same row) when n > 2R+1."""
    big = span(specs)
    if n > 2 * big + 1:
        row = np.where(at < big, at, np.where(at >= n - big, at - (n - big) + big + 1, big))
        main, edge = (a[row] for a in uniform_table(specs))
    else:
        main, edge = uniform_rows(specs, n, at)
    s_main = np.array([(s[0] * dt) ** s[2] for s in specs])[None, :, None]
    s_edge = np.array([(_edge_of(s)[0] * dt) ** s[2] for s in specs])[None, :, None]
    return main / s_main + edge / s_edge


_FIT_BLOCK = 65536
"""Output samples per block of the uniform path."""
_TOEPLITZ_OUT = 32
"""Outputs per row of the blocked Toeplitz product in :func:`correlate_columns`."""


def correlate_columns(x: np.ndarray, taps: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """y[i, k] = Σ_j x[i + j] taps[j, k] for i = 0..n−w, as dense matrix products.

    x (n,) is cut into rows of B + w − 1 samples starting every B samples (a strided view);
    each row times the (B + w − 1, K·B) matrix of shifted taps gives B consecutive outputs of
    all K filters. Cost ≈ n·K·(B + w) multiply-adds in BLAS-3, memory O(n·K) (no (n, w)
    window copy). The outputs go, block by block while in cache, into ``out`` (K, n − w + 1)
    (any strides along K; contiguous along the samples), allocated when None. Returns
    (n − w + 1, K), the transposed view of ``out``.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    n = x.size
    w, k = taps.shape
    nout = n - w + 1
    if out is None:
        out = np.empty((k, max(nout, 0)))
    if nout <= 0:
        return out.T
    b = _TOEPLITZ_OUT
    nb = -(-nout // b)
    xp = np.zeros(nb * b + w - 1)
    xp[:n] = x
    row = b + w - 1
    rows = as_strided(xp, (nb, row), (b * xp.itemsize, xp.itemsize), writeable=False)
    shifted = np.zeros((row, k, b))
    band = np.arange(w)[:, None] + np.arange(b)[None, :]  # (w, b): output r reads x[r + j]
    shifted[band, :, np.arange(b)[None, :]] = taps[:, None, :]
    shifted = shifted.reshape(row, k * b)
    tmp = np.empty((min(nb, _UNIFORM_BLOCK), k * b))
    for s in range(0, nb, _UNIFORM_BLOCK):
        e = min(s + _UNIFORM_BLOCK, nb)
        blk = np.matmul(rows[s:e], shifted, out=tmp[:e - s]).reshape(e - s, k, b).transpose(1, 0, 2)
        lo, hi = s * b, min(e * b, nout)
        full = (hi - lo) // b
        dest = out[:, lo:lo + full * b]
        dest.shape = (k, full, b)  # a view (raises rather than copy)
        dest[...] = blk[:, :full]
        if lo + full * b < hi:
            out[:, lo + full * b:hi] = blk[:, full, :hi - lo - full * b]
    return out.T


def _fit_uniform(t: np.ndarray, x: np.ndarray, specs: Sequence[Spec],
                 out: np.ndarray) -> None:
    """Constant weights; one blocked matrix product for all columns (zero-padded taps)."""
    n = t.shape[0]
    dt = (t[-1] - t[0]) / (n - 1)
    big = max(s[0] for s in specs)
    wbig = 2 * big + 1
    taps = np.zeros((wbig, len(specs)))
    for k, spec in enumerate(specs):
        m, p, j = spec[:3]
        taps[big - m:big + m + 1, k] = uniform_weights(m, p, MAX_DERIV)[m, j, :] / (m * dt) ** j
    xt = np.ascontiguousarray(x.T)
    coords = out.transpose(1, 2, 0)  # (K, 3, N)
    for s in range(big, n - big, _FIT_BLOCK):  # blocks keep the temporaries small and reused
        e = min(s + _FIT_BLOCK, n - big)
        for c in range(3):
            correlate_columns(xt[c, s - big:e + big], taps, out=coords[:, c, s:e])
    # the first and last `big` samples: samples closer to an end than a column's own m use its
    # edge fit (m_e, p_e): shifted window within m_e of the end, centred m_e-window beyond
    cols = tuple(tuple(int(v) for v in s) for s in specs)
    width = 2 * span(cols) + 1
    head, tail = np.arange(big), np.arange(n - big, n)
    out[:big] = np.einsum("bkl,lc->bkc", uniform_column_weights(cols, n, dt, head), x[:width])
    out[n - big:] = np.einsum("bkl,lc->bkc", uniform_column_weights(cols, n, dt, tail), x[n - width:])


def _fit_nonuniform(t: np.ndarray, x: np.ndarray, specs: Sequence[Spec], out: np.ndarray) -> None:
    """The main fits of :func:`fit_columns` on non-uniform times into ``out`` (N, K, 3): per
    half-width, every column's degree and order from one compiled recurrence per window
    (:func:`local_fit.standard_fits`) when the call is large enough, else per (m, p) fit by
    :func:`_fit_general`; in a describe scope the passes also keep what the standard errors'
    Gram matrices of columns on different half-widths need (:mod:`.local_fit_cross`)."""
    by_m: dict[int, list[int]] = {}
    for k, spec in enumerate(specs):
        by_m.setdefault(int(spec[0]), []).append(k)
    cols = out.transpose(1, 2, 0)  # (K, 3, N): the contiguous array behind ``out``
    cross = local_fit_cross.requests((int(s[0]), int(s[1]), int(s[2])) for s in specs)
    for m, ks in by_m.items():
        if local_fit.standard_fits(t, x, m, [(int(specs[k][1]), int(specs[k][2]), k) for k in ks], cols,
                                   cross.get(m)):
            continue
        groups: dict[int, list[int]] = {}
        for k in ks:
            groups.setdefault(int(specs[k][1]), []).append(k)
        for p, kp in groups.items():
            js = [specs[k][2] for k in kp]
            der = _fit_general(t, x, m, p, max(js))
            out[:, kp, :] = der[:, js, :]


def _fit_general(t: np.ndarray, x: np.ndarray, m: int, p: int, jmax: int) -> np.ndarray:
    """Non-uniform timestamps: per-window fits (:func:`fit_at`), in blocks."""
    n = t.shape[0]
    out = np.empty((n, jmax + 1, 3))
    centres = np.clip(np.arange(n), m, n - 1 - m)  # window centre index per sample
    for s in range(0, n, _BLOCK):
        idx = np.arange(s, min(n, s + _BLOCK))
        out[idx] = fit_at(t, x, centres[idx], idx, m, p, jmax)
    return out


def fit_at(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int, p: int,
           jmax: int = MAX_DERIV) -> np.ndarray:
    """Derivatives 0..jmax (b, jmax+1, 3) at samples ``at`` from the degree-p LS fits over the
    windows of 2m+1 samples centred at ``centres`` (both (b,) int), against the real times
    (batched over the samples, :func:`signature.estimation.local_fit.fit_at`; the
    :func:`fit_at_reference` gives the same to rounding)."""
    return local_fit.fit_at(np.ascontiguousarray(t, dtype=np.float64),
                         np.ascontiguousarray(x, dtype=np.float64),
                         np.ascontiguousarray(centres, dtype=np.int64),
                         np.ascontiguousarray(at, dtype=np.int64), int(m), int(p), int(jmax))


def fit_at_reference(t: np.ndarray, x: np.ndarray, centres: np.ndarray, at: np.ndarray, m: int,
                     p: int, jmax: int = MAX_DERIV) -> np.ndarray:
    """:func:`fit_at` with batched numpy normal equations (the tests' reference)."""
    w = 2 * m + 1
    rows = centres - m
    tw = sliding_window_view(t, w)[rows]  # (b, w)
    xw = sliding_window_view(x, w, axis=0)[rows]  # (b, 3, w)
    tc = t[centres]
    h = np.maximum(tw[:, -1] - tc, tc - tw[:, 0])  # half-width in s
    u = (tw - tc[:, None]) / h[:, None]
    u0 = (t[at] - tc) / h
    phi = np.empty((centres.size, w, p + 1))  # Legendre basis by recurrence
    phi[..., 0] = 1.0
    phi[..., 1] = u
    for ell in range(1, p):
        phi[..., ell + 1] = ((2 * ell + 1) * u * phi[..., ell] - ell * phi[..., ell - 1]) / (ell + 1)
    phit = phi.transpose(0, 2, 1)
    gram = phit @ phi  # batched matmuls (einsum has no BLAS path for these)
    rhs = phit @ xw.transpose(0, 2, 1)
    coef = np.linalg.solve(gram, rhs)  # (b, p+1, 3) Legendre coefficients
    d = _basis_derivs_batch(u0, p, jmax)  # (b, J+1, p+1)
    der = d @ coef
    der /= h[:, None, None] ** np.arange(jmax + 1)[None, :, None]
    return der


def _basis_derivs_batch(u0: np.ndarray, p: int, jmax: int) -> np.ndarray:
    """Legendre basis derivatives at many points, grouping equal u0 (0 in the interior)."""
    uniq, inv = np.unique(np.round(u0, 15), return_inverse=True)
    if uniq.size <= 64:
        return _basis_derivs(uniq, p, jmax)[inv]
    return _basis_derivs(u0, p, jmax)


@dataclass(frozen=True, eq=False)
class Invariants:
    """Frenet invariants per sample, all (N,) except ``frames`` (N, 3, 3) columns [T N B] (a
    transposed view of a (3, 3, N) array: each coordinate of each column contiguous)."""

    kappa: np.ndarray
    kappa_s: np.ndarray
    tau: np.ndarray
    tau_s: np.ndarray
    speed: np.ndarray
    frames: np.ndarray
    binormal_norm: np.ndarray
    """|r' × r''| (L²/s³): zero where the osculating plane is undefined."""


_INV_BLOCK = 4096
"""Samples per block of :func:`invariants` (its ~30 temporaries stay in the 2 MB L2 cache: 0.28 ->
0.23 s CPU at 10⁶ samples against 32768)."""


def _invariants_block(d: np.ndarray, out: list[np.ndarray], frames: np.ndarray) -> None:
    """The §2 formulas on the coordinate arrays of d (B, 5, 3) into ``out`` (κ, κ_s, τ, τ_s,
    speed, |r′×r″|, each (B,)) and ``frames`` (3, 3, B) (coordinate, column [T N B], sample)."""
    # contiguous copies: d is usually a strided view of the fit columns, and every formula below
    # reads each coordinate several times
    x1, y1, z1 = (np.ascontiguousarray(d[:, 1, c]) for c in range(3))
    x2, y2, z2 = (np.ascontiguousarray(d[:, 2, c]) for c in range(3))
    x3, y3, z3 = (np.ascontiguousarray(d[:, 3, c]) for c in range(3))
    x4, y4, z4 = (np.ascontiguousarray(d[:, 4, c]) for c in range(3))
    cx, cy, cz = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    cn2 = cx * cx + cy * cy + cz * cz
    cn = np.sqrt(cn2)
    v2 = x1 * x1 + y1 * y1 + z1 * z1
    v = np.sqrt(v2)
    v3 = v2 * v
    q = cx * (y1 * z3 - z1 * y3) + cy * (z1 * x3 - x1 * z3) + cz * (x1 * y3 - y1 * x3)
    det3 = cx * x3 + cy * y3 + cz * z3
    det4 = cx * x4 + cy * y4 + cz * z4
    dot12 = x1 * x2 + y1 * y2 + z1 * z2
    out[0][:] = cn / v3
    out[1][:] = (q / (cn * v3) - 3.0 * cn * dot12 / (v3 * v2)) / v
    out[2][:] = det3 / cn2
    out[3][:] = (det4 / cn2 - 2.0 * det3 * q / (cn2 * cn2)) / v
    out[4][:] = v
    out[5][:] = cn
    tx, ty, tz = x1 / v, y1 / v, z1 / v
    bx, by, bz = cx / cn, cy / cn, cz / cn
    frames[0, 0], frames[1, 0], frames[2, 0] = tx, ty, tz
    frames[0, 2], frames[1, 2], frames[2, 2] = bx, by, bz
    np.subtract(by * tz, bz * ty, out=frames[0, 1])
    np.subtract(bz * tx, bx * tz, out=frames[1, 1])
    np.subtract(bx * ty, by * tx, out=frames[2, 1])


def invariants(derivs: np.ndarray) -> Invariants:
    """κ, κ_s, τ, τ_s, speed and frames from derivatives 0..4, (N, 5, 3) (docs/estimation.md, polyfit).

    Where |r' × r''| = 0 the frame's N, B and τ, τ_s are NaN; where |r'| = 0 everything is NaN.
    The §2 formulas on the coordinate arrays, in blocks of samples (the independent reference is
    ``signature.curves``).
    """
    derivs = np.asarray(derivs, dtype=np.float64)
    if derivs.ndim != 3 or derivs.shape[1] < MAX_DERIV + 1 or derivs.shape[2] != 3:
        raise InputError(f"invariants need derivatives of shape (N, {MAX_DERIV + 1}, 3), got {derivs.shape}")
    n = derivs.shape[0]
    out = [np.empty(n) for _ in range(6)]
    frames = np.empty((3, 3, n))  # each coordinate of each column contiguous
    with np.errstate(divide="ignore", invalid="ignore"):
        for s in range(0, n, _INV_BLOCK):
            e = min(n, s + _INV_BLOCK)
            _invariants_block(derivs[s:e], [a[s:e] for a in out], frames[:, :, s:e])
    return Invariants(out[0], out[1], out[2], out[3], out[4], frames.transpose(2, 0, 1), out[5])
