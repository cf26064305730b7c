"""First-order (delta-method) standard errors of the Frenet invariants, vectorised over samples.

The derivative estimates [r′, r″, r‴, r⁗, r‴_τ] of a sample have error covariance σ²·G ⊗ I₃
(G the 5×5 Gram matrix of their linear weights, :func:`signature.estimation.linear_weights.column_weights`),
and var f ≈ σ² Σ_ab G_ab ∇_a f·∇_b f for each invariant f. Both the variance and the invariants
are unchanged by a rotation, so everything is computed in the sample's own Frenet frame
[T N B] of r′, r″: there r′ = (v, 0, 0), r″ = (a, w, 0) (v = |r′|, a = T·r″, w = |r′×r″|/v,
C = |r′×r″| = v·w) and r‴, r⁗, r‴_τ have components (x, y, z). The invariants are

    κ = w/v²,  κ_s = y₃/v³ − 3aw/v⁴,  τ = z_τ/C,  τ_s = z₄/(Cv) − 2y₃z₃/C²,

and their gradients with respect to each derivative column, written out in :func:`_var_block`,
are short vectors with fixed zeros (∂κ/∂r‴ = 0; ∂κ/∂r′ has no B component; ∂τ_s/∂r⁗ = B/(Cv)),
so each variance is a small quadratic form in a handful of per-sample scalars, expanded by hand
(shared terms computed once): about 220 elementwise numpy operations per block of samples in
all, the projections onto the frame included (the previous chain rule in world coordinates
took about 500). The tests check the gradients against finite differences of the invariant
formulas and the variances against Monte Carlo.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_BLOCK = 8192
"""Samples per block: each of the ~220 numpy operations costs a fixed ~1 µs besides its
elements, so fewer, longer blocks are cheaper (at 10⁶ samples, grid step 7, interleaved CPU:
512: 174 ms, 2048: 102 ms, 4096: 84 ms, 8192: 72 ms); the ~60 temporaries of a block take
~4 MB."""

def _var_block(d: Sequence[np.ndarray], gram: np.ndarray, sigma2: float, out: np.ndarray) -> None:
    """out (5, B) = σ²·var of κ, κ_s, τ, τ_s, speed; ``d`` five (B, 3) derivative columns;
    ``gram`` (5, 5) or (5, 5, B). The gradients in the Frenet frame (module docstring), each
    scaled by a power of v or C so that its components are short products; G_ab is
    ``gram[a, b]`` (a scalar or a contiguous row of the B samples)."""
    same_tau = d[4] is d[2]  # τ from κ_s's r‴: one copy, one projection
    (p1, p2, p3), (q1, q2, q3), *rest = (np.ascontiguousarray(c.T) for c in d[:4 if same_tau else 5])
    gg = gram
    g00, g01, g02, g03, g04 = gg[0]
    g11, g12, g13, g14 = gg[1, 1:]
    g22, g23, g33, g44 = gg[2, 2], gg[2, 3], gg[3, 3], gg[4, 4]
    v2 = p1 * p1 + p2 * p2 + p3 * p3
    v = np.sqrt(v2)
    c1, c2, c3 = p2 * q3 - p3 * q2, p3 * q1 - p1 * q3, p1 * q2 - p2 * q1  # r′ × r″
    cn2 = c1 * c1 + c2 * c2 + c3 * c3
    cc = np.sqrt(cn2)  # C
    iv, ic = 1.0 / v, 1.0 / cc
    a = (p1 * q1 + p2 * q2 + p3 * q3) * iv
    w = cc * iv
    t1, t2, t3 = p1 * iv, p2 * iv, p3 * iv
    b1, b2, b3 = c1 * ic, c2 * ic, c3 * ic
    n1, n2, n3 = b2 * t3 - b3 * t2, b3 * t1 - b1 * t3, b1 * t2 - b2 * t1
    (x3, y3, z3), (x4, y4, z4), *tau_r3 = (
        (t1 * r[0] + t2 * r[1] + t3 * r[2], n1 * r[0] + n2 * r[1] + n3 * r[2],
         b1 * r[0] + b2 * r[1] + b3 * r[2]) for r in rest)
    xt, yt, zt = (x3, y3, z3) if same_tau else tau_r3[0]
    a2, w2, av = a * a, w * w, a * v
    qav = g00 * a2 - 2.0 * g01 * av + g11 * v2  # the form of (a, −v) on columns r′, r″
    iv2 = iv * iv
    iv4 = iv2 * iv2
    # κ = w/v²; v³∇: r′ (−2w, −a, 0), r″ (0, v, 0)
    var = [(4.0 * g00 * w2 + qav) * (iv4 * iv2)]
    # κ_s = y₃/v³ − 3aw/v⁴; v⁴∇: r′ (12aw/v − 3y₃, 3(a² − w²)/v − x₃, −az₃v/C),
    # r″ (−3w, −3a, z₃v²/C), r‴ (0, v, 0)
    al = 12.0 * a * w * iv - 3.0 * y3
    ga = 3.0 * (a2 - w2) * iv - x3
    zv = z3 * v * ic
    var.append((g00 * al * al - 6.0 * g01 * al * w + 9.0 * g11 * w2
                + ga * (g00 * ga - 6.0 * g01 * a + 2.0 * g02 * v) + 9.0 * g11 * a2 + g22 * v2
                - 6.0 * g12 * av + zv * zv * qav) * (iv4 * iv4))
    # τ = z_τ/C; C²∇: r′ (−w z_τ, a z_τ, u), r″ (0, −v z_τ, −s), r‴_τ (0, 0, C), u = a y_τ − w x_τ,
    # s = v y_τ
    u = a * yt - w * xt
    sy = v * yt
    ic2 = ic * ic
    var.append((zt * zt * (g00 * w2 + qav) + u * (g00 * u - 2.0 * g01 * sy) + g11 * sy * sy
                + 2.0 * cc * (g04 * u - g14 * sy) + g44 * cn2) * (ic2 * ic2))
    # τ_s = z₄/(Cv) − 2y₃z₃/C²; C³v∇: r′ (w(4vy₃z₃ − 2Cz₄), 2Cx₃z₃ − aH_z, aH_y − wH_x),
    # r″ (0, vH_z, −vH_y), r‴ (0, −2Cvz₃, −2Cvy₃), r⁗ (0, 0, C²) with H_x = Cx₄ − 2vx₃y₃,
    # H_y = Cy₄ + 2v(z₃² − y₃²), H_z = 4vy₃z₃ − Cz₄
    v2y = 2.0 * v * y3
    hx = cc * x4 - v2y * x3
    hy = cc * y4 + 2.0 * v * z3 * z3 - v2y * y3
    cz4 = cc * z4
    hz = 2.0 * v2y * z3 - cz4
    tt = w * (hz - cz4)
    m0 = 2.0 * cc * x3 * z3 - a * hz
    m1 = v * hz
    m2 = -2.0 * cc * v * z3
    k0 = a * hy - w * hx
    k1 = -v * hy
    k2 = -cc * v2y
    var.append((g00 * tt * tt
                + m0 * (g00 * m0 + 2.0 * (g01 * m1 + g02 * m2)) + m1 * (g11 * m1 + 2.0 * g12 * m2)
                + g22 * m2 * m2
                + k0 * (g00 * k0 + 2.0 * (g01 * k1 + g02 * k2 + g03 * cn2))
                + k1 * (g11 * k1 + 2.0 * (g12 * k2 + g13 * cn2)) + k2 * (g22 * k2 + 2.0 * g23 * cn2)
                + g33 * cn2 * cn2) * (ic2 * ic2 * ic2 * iv2))
    for k, vk in enumerate(var):
        np.multiply(vk, sigma2, out=out[k])
    out[4] = sigma2 * gram[0, 0]  # ∇|r′| = T, |T| = 1


def same_views(cols: Sequence[np.ndarray], index: slice | np.ndarray) -> list[np.ndarray]:
    """``[c[index] for c in cols]``, an array repeated in ``cols`` (the same memory, shape and
    strides, e.g. two views of r‴ for κ_s and τ) indexed once and repeated as the same object
    (:func:`delta_var` then projects it once)."""
    done: dict[tuple, np.ndarray] = {}
    out = []
    for c in cols:
        key = (c.__array_interface__["data"][0], c.shape, c.strides, c.dtype.str)
        if key not in done:
            done[key] = c[index]
        out.append(done[key])
    return out


def delta_var(d: np.ndarray | Sequence[np.ndarray], gram: np.ndarray, sigma: float,
              out: np.ndarray | None = None) -> np.ndarray:
    """(5, N) variances of κ, κ_s, τ, τ_s and speed (C-contiguous rows: each channel's samples
    contiguous).

    Args:
        d: the derivative estimates [r′, r″, r‴, r⁗, r‴_τ] (L/s^j): (N, 5, 3), or five (N, 3)
            arrays (views are fine: no stacked copy is made; r‴_τ the same object as r‴ when τ
            uses κ_s's fit: projected once).
        gram: (5, 5) (one matrix for every sample) or (5, 5, N) (per sample, the samples last:
            each entry's row contiguous) Gram matrices of their weights (1/s^(j_a + j_b)).
        sigma: position-noise σ per coordinate, L.
        out: (5, N) to write into (returned).
    """
    cols = [d[:, k] for k in range(5)] if isinstance(d, np.ndarray) else same_views(d, slice(None))
    n = cols[0].shape[0]
    out = np.empty((5, n)) if out is None else out
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in range(0, n, _BLOCK):
            e = min(n, s + _BLOCK)
            _var_block(same_views(cols, slice(s, e)), gram if gram.ndim == 2 else gram[:, :, s:e],
                       float(sigma) ** 2, out[:, s:e])
    return out
