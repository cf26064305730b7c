"""The compiled fits pass of a short uniform-time describe() after its window choice
(:mod:`.short_pass`): every local-fit column, the Frenet invariants, τ from its own r‴ fit and the
curvature edge refit in one compiled call (~150 numpy calls on the general path).

The operations are those of :func:`short_pass._numpy_pass`, in its order, so the two give the
same bits (tests/signature/test_short_pass.py): each fit sums its filter's taps one by one from
the first (the weights of :func:`polyfit.uniform_table`, the first and last samples' rows over
their whole width, zeros included), the invariants follow :func:`polyfit._invariants_block`'s
expressions (no ``fastmath``: nothing is reassociated or contracted), the separate τ's dot
product is summed from +0 as numpy's einsum sums it. Against the general path
(:func:`polyfit.fit_columns`: BLAS products over zero-padded taps; :func:`polyfit.fit_at` for the
edge refit) the fits agree to rounding.
"""

from __future__ import annotations

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit


@lazy_jit(cache=True, error_model="numpy")
def _invariants_at(d, k3, i, inv, frames):  # pragma: no cover - compiled
    """κ, κ_s, τ, τ_s, speed, |r′×r″| of sample ``i`` into ``inv[:, i]`` (6, N) and its frame into
    ``frames[:, :, i]`` (3, 3, N): ``d`` (K, 3, N) fit columns whose 1..4 are r′..r⁗ (r‴ column
    ``k3``), the expressions of polyfit._invariants_block in its order."""
    x1, y1, z1 = d[1, 0, i], d[1, 1, i], d[1, 2, i]
    x2, y2, z2 = d[2, 0, i], d[2, 1, i], d[2, 2, i]
    x3, y3, z3 = d[k3, 0, i], d[k3, 1, i], d[k3, 2, i]
    x4, y4, z4 = d[4, 0, i], d[4, 1, i], d[4, 2, i]
    cx = y1 * z2 - z1 * y2
    cy = z1 * x2 - x1 * z2
    cz = x1 * y2 - y1 * x2
    cn2 = cx * cx + cy * cy + cz * cz
    cn = np.sqrt(cn2)
    v2 = x1 * x1 + y1 * y1 + z1 * z1
    v = np.sqrt(v2)
    v3 = v2 * v
    q = cx * (y1 * z3 - z1 * y3) + cy * (z1 * x3 - x1 * z3) + cz * (x1 * y3 - y1 * x3)
    det3 = cx * x3 + cy * y3 + cz * z3
    det4 = cx * x4 + cy * y4 + cz * z4
    dot12 = x1 * x2 + y1 * y2 + z1 * z2
    inv[0, i] = cn / v3
    inv[1, i] = (q / (cn * v3) - 3.0 * cn * dot12 / (v3 * v2)) / v
    inv[2, i] = det3 / cn2
    inv[3, i] = (det4 / cn2 - 2.0 * det3 * q / (cn2 * cn2)) / v
    inv[4, i] = v
    inv[5, i] = cn
    tx, ty, tz = x1 / v, y1 / v, z1 / v
    bx, by, bz = cx / cn, cy / cn, cz / cn
    frames[0, 0, i], frames[1, 0, i], frames[2, 0, i] = tx, ty, tz
    frames[0, 2, i], frames[1, 2, i], frames[2, 2, i] = bx, by, bz
    frames[0, 1, i] = by * tz - bz * ty
    frames[1, 1, i] = bz * tx - bx * tz
    frames[2, 1, i] = bx * ty - by * tx


@lazy_jit(cache=True, error_model="numpy")
def _separate_tau(d, k, i, inv, frames):  # pragma: no cover - compiled
    """τ of sample ``i`` from its own r‴ column ``k`` of ``d``: (B·r‴)/|r′×r″|, into ``inv[2, i]``
    (the dot product summed from +0 as numpy's einsum sums it: a zero is +0)."""
    dot = 0.0
    dot += frames[0, 2, i] * d[k, 0, i]
    dot += frames[1, 2, i] * d[k, 1, i]
    dot += frames[2, 2, i] * d[k, 2, i]
    inv[2, i] = dot / inv[5, i]


@lazy_jit(cache=True, error_model="numpy")
def short_fits_kernel(x, origin, main, edge, half, scale_main, scale_edge, big, tau_col, edge_w,
                      edge_m, edge_scale, out, inv, frames, at, d2_edge, inv_e, frames_e
                      ):  # pragma: no cover - compiled
    """The fits, invariants and curvature edge refit of :func:`short_pass.fits_and_invariants`.

    Parameters
    ----------
    x : (3, N) positions relative to ``origin`` (3,) (L), each coordinate contiguous.
    main, edge : (2R+1, K, 2R+1) unscaled weight rows of :func:`polyfit.uniform_table`.
    half : (K,) int, each column's main half-width m_k; ``scale_main``, ``scale_edge`` (K,) its
        (m_k·Δt)^j and (m_e·Δt)^j.
    big : int, the largest main half-width (samples ``big`` … N−1−``big`` are interior for all).
    tau_col : int, the column of τ's own r‴ fit, or −1 (τ from column 3).
    edge_w : (2m_e+1, 2m_e+1) unscaled order-2 rows of the curvature edge fit, ``edge_m`` its
        half-width m_e (0: no refit), ``edge_scale`` (m_e·Δt)².
    out : (K, 3, N) the fits (written; ``origin`` added to column 0, the positions).
    inv : (6, N) κ, κ_s, τ, τ_s, speed, |r′×r″|; frames : (3, 3, N) [T N B] (written).
    at : (k,) int, the refitted samples; d2_edge : (k, 3) their edge r″ (written); ``inv_e``
        (6, k), ``frames_e`` (3, 3, k) work space (the edge samples keep the main fit's frame and
        speed; κ, κ_s, τ, τ_s and |r′×r″| take the edge r″).
    """
    n = x.shape[1]
    r = (main.shape[0] - 1) // 2
    width = 2 * r + 1
    taps = np.empty(width)
    wrow = np.empty(width)
    cnt = n - 2 * big
    for k in range(half.size):
        m = half[k]
        sm = scale_main[k]
        se = scale_edge[k]
        for ell in range(2 * m + 1):
            taps[ell] = main[r, k, r - m + ell] / sm
        for c in range(3):
            # interior: the centred filter over the column's own 2m+1 taps, summed tap by tap
            # from the first (each output in tap order; the loop over the samples vectorises)
            dst = out[k, c, big:big + cnt]
            src = x[c, big - m:big - m + cnt]
            w = taps[0]
            for q in range(cnt):
                dst[q] = w * src[q]
            for ell in range(1, 2 * m + 1):
                w = taps[ell]
                src = x[c, big + ell - m:big + ell - m + cnt]
                for q in range(cnt):
                    dst[q] += w * src[q]
        for i in range(big):  # the first and last `big` samples: the windows at the ends
            for e, at0, dest in ((i, 0, i), (2 * r - i, n - width, n - 1 - i)):  # row 2R − i: n − 1 − i
                for ell in range(width):  # numpy's weights: main/(m·Δt)^j + edge/(m_e·Δt)^j
                    wrow[ell] = main[e, k, ell] / sm + edge[e, k, ell] / se
                for c in range(3):  # every tap of the row in order, from the first (zeros too)
                    acc = wrow[0] * x[c, at0]
                    for ell in range(1, width):
                        acc += wrow[ell] * x[c, at0 + ell]
                    out[k, c, dest] = acc
    for c in range(3):
        for i in range(n):
            out[0, c, i] += origin[c]
    for i in range(n):
        _invariants_at(out, 3, i, inv, frames)
        if tau_col >= 0:
            _separate_tau(out, tau_col, i, inv, frames)
    if edge_m == 0:
        return
    we = 2 * edge_m + 1
    d = np.empty((5, 3, at.size))  # the edge samples' derivatives with the edge r″
    for a in range(at.size):
        i = at[a]
        centre = min(max(i, edge_m), n - 1 - edge_m)
        e = i - centre + edge_m
        for c in range(3):
            acc = (edge_w[e, 0] / edge_scale) * x[c, centre - edge_m]
            for ell in range(1, we):
                acc += (edge_w[e, ell] / edge_scale) * x[c, centre - edge_m + ell]
            d2_edge[a, c] = acc
            for j in range(5):
                d[j, c, a] = out[j, c, i]
            d[2, c, a] = acc
            if tau_col >= 0:
                d[0, c, a] = out[tau_col, c, i]  # τ's own r‴ (column 0 is not read)
    for a in range(at.size):
        _invariants_at(d, 3, a, inv_e, frames_e)
        if tau_col >= 0:
            _separate_tau(d, 0, a, inv_e, frames_e)
        i = at[a]
        inv[0, i] = inv_e[0, a]
        inv[1, i] = inv_e[1, a]
        inv[2, i] = inv_e[2, a]
        inv[3, i] = inv_e[3, a]
        inv[5, i] = inv_e[5, a]


KERNELS = (short_fits_kernel,)
"""The compiled kernels of :mod:`.short_pass` (for :func:`short_path.use_compiled`; the helpers
compile as their callees)."""
