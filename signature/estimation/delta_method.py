"""First-order (delta-method) standard errors of the Frenet invariants, vectorised over samples.

The derivative estimates [r′, r″, r‴, r⁗, r‴_τ] of a sample have error covariance σ²·G ⊗ I₃
(G the 5×5 Gram matrix of their linear weights, :func:`signature.estimation.uncertainty.column_weights`),
and var f ≈ σ² Σ_ab G_ab ∇_a f·∇_b f for each invariant f. Both the variance and the invariants
are unchanged by a rotation, so everything is computed in the sample's own Frenet frame
[T N B] of r′, r″: there r′ = (v, 0, 0), r″ = (a, w, 0) (v = |r′|, a = T·r″, w = |r′×r″|/v,
C = |r′×r″| = v·w) and r‴, r⁗, r‴_τ have components (x, y, z). The invariants are

    κ = w/v²,  κ_s = y₃/v³ − 3aw/v⁴,  τ = z_τ/C,  τ_s = z₄/(Cv) − 2y₃z₃/C²,

and their gradients with respect to each derivative column, written out below, are short
vectors with fixed zeros (∂κ/∂r‴ = 0, ∂τ/∂r′ has no … ), so each variance is a small quadratic
form in a handful of per-sample scalars: about 250 elementwise numpy operations per block of
samples in all (projections onto the frame included). The tests check the gradients against
finite differences of the invariant formulas and the variances against Monte Carlo.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_BLOCK = 4096
"""Samples per block (the ~60 temporaries of one block stay in cache)."""

Comp = np.ndarray | None
"""One component of a gradient over the samples of a block, (B,); None where it is 0."""


def _quadratic(gram: Sequence[Sequence[np.ndarray | float]], g: Sequence[Comp]) -> np.ndarray:
    """Σ_ab G_ab g_a g_b over the columns a, b whose component g is not None (B,)."""
    idx = [a for a, x in enumerate(g) if x is not None]
    s = None
    for i, a in enumerate(idx):
        ga = g[a]
        inner = gram[a][a] * ga
        for b in idx[i + 1:]:
            inner = inner + 2.0 * gram[a][b] * g[b]
        term = inner * ga
        s = term if s is None else s + term
    return s


def _se_block(d: Sequence[np.ndarray], gram: np.ndarray, sigma: float, out: np.ndarray) -> None:
    """out (B, 5) = σ·√var of κ, κ_s, τ, τ_s, speed; ``d`` five (B, 3) derivative columns;
    ``gram`` (1 or B, 5, 5)."""
    (p1, p2, p3), (q1, q2, q3), *rest = (np.ascontiguousarray(c.T) for c in d)
    gg = gram[0] if gram.shape[0] == 1 else gram.transpose(1, 2, 0)  # (5, 5[, B])
    g = [[gg[a, b] for b in range(5)] for a in range(5)]
    v2 = p1 * p1 + p2 * p2 + p3 * p3
    v = np.sqrt(v2)
    c1, c2, c3 = p2 * q3 - p3 * q2, p3 * q1 - p1 * q3, p1 * q2 - p2 * q1  # r′ × r″
    cc = np.sqrt(c1 * c1 + c2 * c2 + c3 * c3)  # C
    iv, ic = 1.0 / v, 1.0 / cc
    a = (p1 * q1 + p2 * q2 + p3 * q3) * iv
    w = cc * iv
    t1, t2, t3 = p1 * iv, p2 * iv, p3 * iv
    b1, b2, b3 = c1 * ic, c2 * ic, c3 * ic
    n1, n2, n3 = b2 * t3 - b3 * t2, b3 * t1 - b1 * t3, b1 * t2 - b2 * t1
    (x3, y3, z3), (x4, y4, z4), (xt, yt, zt) = (
        (t1 * r[0] + t2 * r[1] + t3 * r[2], n1 * r[0] + n2 * r[1] + n3 * r[2],
         b1 * r[0] + b2 * r[1] + b3 * r[2]) for r in rest)
    iv2 = iv * iv
    iv3, iv4 = iv2 * iv, iv2 * iv2
    ic2 = ic * ic
    # κ = w/v²: ∇_r′ = (−2κ/v, −a/v³, 0), ∇_r″ = (0, 1/v², 0)
    kap = w * iv2
    var = [_quadratic(g, (-2.0 * kap * iv, None)) + _quadratic(g, (-a * iv3, iv2))]
    # κ_s = y₃/v³ − 3aw/v⁴: ∇_r′ = (12aC/v⁶ − 3y₃/v⁴, 3a²/v⁵ − 3C²/v⁷ − x₃/v⁴, −a z₃/(Cv³)),
    # ∇_r″ = (−3C/v⁵, −3a/v⁴, z₃/(Cv²)), ∇_r‴ = (0, 1/v³, 0)
    a3 = 3.0 * a * iv
    z3c = z3 * ic * iv2
    var.append(_quadratic(g, ((4.0 * a3 * w - 3.0 * y3) * iv4, -3.0 * w * iv4))
               + _quadratic(g, ((a3 * a - 3.0 * w * w * iv - x3) * iv4, -a3 * iv3, iv3))
               + _quadratic(g, (-a * iv * z3c, z3c)))
    # τ = z_τ/C: ∇_r′ = (−w z_τ, a z_τ, a y_τ − w x_τ)/C², ∇_r″ = (0, −v z_τ, −v y_τ)/C²,
    # ∇_r‴_τ = (0, 0, 1/C)
    zc = zt * ic2
    var.append(_quadratic(g, (-w * zc, None))
               + _quadratic(g, (a * zc, -v * zc))
               + _quadratic(g, ((a * yt - w * xt) * ic2, -v * yt * ic2, None, None, ic)))
    # τ_s = z₄/(Cv) − 2y₃z₃/C² with h = ∇_c-part (h_x, h_y, h_z):
    # h_x = x₄/(C²v) − 2x₃y₃/C³, h_y = y₄/(C²v) + 2(z₃² − y₃²)/C³, h_z = 4y₃z₃/C³ − z₄/(C²v);
    # ∇_r′ = (w h_z − τ_s/v − 2y₃z₃/(C²v), −a h_z + 2x₃z₃/(C²v), a h_y − w h_x),
    # ∇_r″ = (0, v h_z, −v h_y), ∇_r‴ = (0, −2z₃/C², −2y₃/C²), ∇_r⁗ = (0, 0, 1/(Cv))
    icv = ic * iv
    ic2v = ic * icv
    ic3 = ic2 * ic
    yz = y3 * z3
    taus = z4 * icv - 2.0 * yz * ic2
    hx = x4 * ic2v - 2.0 * x3 * y3 * ic3
    hy = y4 * ic2v + 2.0 * (z3 * z3 - y3 * y3) * ic3
    hz = 4.0 * yz * ic3 - z4 * ic2v
    var.append(_quadratic(g, (w * hz - taus * iv - 2.0 * yz * ic2v, None))
               + _quadratic(g, (2.0 * x3 * z3 * ic2v - a * hz, v * hz, -2.0 * z3 * ic2))
               + _quadratic(g, (a * hy - w * hx, -v * hy, -2.0 * y3 * ic2, icv)))
    for k, vk in enumerate(var):
        np.sqrt(vk, out=vk)
        np.multiply(vk, sigma, out=out[:, k])
    out[:, 4] = sigma * np.sqrt(gram[:, 0, 0])  # ∇|r′| = T, |T| = 1


def delta_se(d: np.ndarray | Sequence[np.ndarray], gram: np.ndarray, sigma: float,
             out: np.ndarray | None = None) -> np.ndarray:
    """(N, 5) standard errors of κ, κ_s, τ, τ_s and speed.

    Args:
        d: the derivative estimates [r′, r″, r‴, r⁗, r‴_τ] (L/s^j): (N, 5, 3), or five (N, 3)
            arrays (views are fine: no stacked copy is made).
        gram: (N, 5, 5) or (1, 5, 5) (one matrix for every sample) Gram matrices of their weights
            (1/s^(j_a + j_b)).
        sigma: position-noise σ per coordinate, L.
        out: (N, 5) to write into (returned).
    """
    cols = [d[:, k] for k in range(5)] if isinstance(d, np.ndarray) else list(d)
    n = cols[0].shape[0]
    out = np.empty((n, 5)) if out is None else out
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in range(0, n, _BLOCK):
            e = min(n, s + _BLOCK)
            _se_block([c[s:e] for c in cols], gram if gram.shape[0] == 1 else gram[s:e], float(sigma),
                      out[s:e])
    return out
