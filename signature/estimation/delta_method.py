"""First-order (delta-method) standard errors of the Frenet invariants, vectorised over samples.

The derivative estimates [r′, r″, r‴, r⁗, r‴_τ] of a sample have error covariance σ²·G ⊗ I₃
(G the 5×5 Gram matrix of their linear weights, :func:`signature.estimation.uncertainty.column_weights`).
Each invariant is written as f(cn2, v2, q, det3, det3t, det4, dot12) of the scalars
c = r′×r″, cn2 = |c|², v2 = |r′|², e = r′×r‴, q = c·e, det3 = c·r‴, det3t = c·r‴_τ,
det4 = c·r⁗, dot12 = r′·r″; its gradient with respect to each derivative column follows by the
chain rule (:func:`_quadratic_form`), and var f ≈ σ² ∇fᵀ G ∇f. Vectors are triples of (B,)
arrays (their x, y, z components), so every step is one elementwise numpy operation over the B
samples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_BLOCK = 8192
"""Samples per block (the temporaries of one block stay in cache; about 80 of them live)."""


Vec = tuple[np.ndarray, np.ndarray, np.ndarray]
"""A 3-vector per sample: its x, y, z components, (B,) each."""


def _dot(a: Vec, b: Vec) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _axpy(y: Vec | None, a: np.ndarray | float, x: Vec) -> Vec:
    """y + a·x (a scalar or (B,)); x·a when y is None."""
    if y is None:
        return (a * x[0], a * x[1], a * x[2])
    return (y[0] + a * x[0], y[1] + a * x[1], y[2] + a * x[2])


def _add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _quadratic_form(gram: np.ndarray, d: tuple[Vec, ...], c: Vec, e: Vec,
                    grads: dict[str, np.ndarray | float]) -> np.ndarray:
    """∇fᵀ G ∇f (B,) for f with the partial derivatives ``grads`` (keys cn2, v2, q, det3,
    det3t, det4, dot12; missing keys are 0) with respect to the scalars of the module docstring.

    ``gram`` (B or 1, 5, 5); ``d`` = (r′, r″, r‴, r⁗, r‴_τ); c = r′×r″, e = r′×r‴ (:data:`Vec`)."""
    d1, d2, d3, d4, d3t = d
    gc = _axpy(None, 2.0 * grads["cn2"], c)  # ∂f/∂c
    for key, vec in (("q", e), ("det3", d3), ("det3t", d3t), ("det4", d4)):
        if key in grads:
            gc = _axpy(gc, grads[key], vec)
    g0 = _cross(d2, gc)  # ∂f/∂r′ (c = r′×r″, e = r′×r‴)
    g1 = _cross(gc, d1)  # ∂f/∂r″
    # ∂f/∂r‴ (None: zero); ∂f/∂r⁗ = g_det4·c, ∂f/∂r‴_τ = g_det3t·c
    g2 = _axpy(None, grads["det3"], c) if "det3" in grads else None
    if "v2" in grads:
        g0 = _axpy(g0, 2.0 * grads["v2"], d1)
    if "dot12" in grads:
        g0 = _axpy(g0, grads["dot12"], d2)
        g1 = _axpy(g1, grads["dot12"], d1)
    if "q" in grads:
        ge = _axpy(None, grads["q"], c)  # ∂f/∂e
        g0 = _add(g0, _cross(d3, ge))
        cr = _cross(ge, d1)
        g2 = cr if g2 is None else _add(g2, cr)
    gg = gram[0] if gram.shape[0] == 1 else gram.transpose(1, 2, 0)  # (5, 5[, B])
    s = gg[0, 0] * _dot(g0, g0) + gg[1, 1] * _dot(g1, g1) + 2.0 * gg[0, 1] * _dot(g0, g1)
    if g2 is not None:
        s = s + gg[2, 2] * _dot(g2, g2) + 2.0 * (gg[0, 2] * _dot(g0, g2) + gg[1, 2] * _dot(g1, g2))
    if "det4" in grads or "det3t" in grads:
        cc = _dot(c, c)
        cg = [_dot(g0, c), _dot(g1, c), _dot(g2, c) if g2 is not None else 0.0]
        for key, col in (("det4", 3), ("det3t", 4)):
            if key in grads:
                a = grads[key]
                s = s + a * (a * gg[col, col] * cc + 2.0 * (gg[0, col] * cg[0] + gg[1, col] * cg[1]
                                                           + gg[2, col] * cg[2]))
        if "det4" in grads and "det3t" in grads:
            s = s + 2.0 * gg[3, 4] * grads["det4"] * grads["det3t"] * cc
    return s


def _se_block(d: Sequence[np.ndarray], gram: np.ndarray, sigma: float, out: np.ndarray) -> None:
    """out (B, 5) = σ·√(∇fᵀ G ∇f) for f = κ, κ_s, τ, τ_s, speed; d five (B, 3) columns."""
    dv = tuple(tuple(np.ascontiguousarray(col[:, i]) for i in range(3)) for col in d)
    d1, d2, d3, d4, d3t = dv
    c = _cross(d1, d2)
    e = _cross(d1, d3)
    cn2 = _dot(c, c)
    cn = np.sqrt(cn2)
    v2 = _dot(d1, d1)
    v = np.sqrt(v2)
    q, det3, det3t, det4, dot12 = _dot(c, e), _dot(c, d3), _dot(c, d3t), _dot(c, d4), _dot(d1, d2)
    kap = cn / (v2 * v)
    v4 = v2 * v2
    taus = det4 / (cn2 * v) - 2.0 * det3 * q / (cn2 * cn2 * v)
    grads = (
        {"cn2": 0.5 * kap / cn2, "v2": -1.5 * kap / v2},
        {"cn2": -0.5 * q / (cn2 * cn * v4) - 1.5 * dot12 / (cn * v4 * v2),
         "v2": -2.0 * q / (cn * v4 * v2) + 9.0 * dot12 * cn / (v4 * v4), "q": 1.0 / (cn * v4),
         "dot12": -3.0 * cn / (v4 * v2)},
        {"cn2": -det3t / (cn2 * cn2), "det3t": 1.0 / cn2},
        {"cn2": -det4 / (cn2 * cn2 * v) + 4.0 * det3 * q / (cn2 * cn2 * cn2 * v), "v2": -0.5 * taus / v2,
         "q": -2.0 * det3 / (cn2 * cn2 * v), "det3": -2.0 * q / (cn2 * cn2 * v), "det4": 1.0 / (cn2 * v)},
    )
    for k, g in enumerate(grads):
        out[:, k] = sigma * np.sqrt(_quadratic_form(gram, dv, c, e, g))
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
