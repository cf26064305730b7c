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
from trajsig.signature.estimation import se_kernel_rule
from trajsig.signature.lazy_jit import lazy_jit

_BLOCK = 8192
"""Samples per block: each of the ~220 numpy operations costs a fixed ~1 µs besides its
elements, so fewer, longer blocks are cheaper (at 10⁶ samples, grid step 7, interleaved CPU:
512: 174 ms, 2048: 102 ms, 4096: 84 ms, 8192: 72 ms); the ~60 temporaries of a block take
~4 MB."""

COMPILED_MIN = 50_000
"""Samples of a :func:`delta_var` call from which its compiled loop runs (:func:`_var_loop`,
:mod:`signature.lazy_jit`) when numba's cache holds it (5× that without: the rule of
:mod:`.se_kernel_rule`, which also follows ``TRAJSIG_SHORT_KERNEL``), and every call once it is
compiled in the process: the same operations on scalars, so the same bits as the numpy blocks
(tests/signature/test_se_compiled.py); ~2.7× less CPU on 60 000 samples (11.5–14.8 → 4.3–5.3 ms
in session 10's ad-hoc timing loop at load 16–18, not a bench script; docs/performance.md
"τ smoothing"), against numba's import and cached load once per process."""
UNLOADED_MIN = 4_000_000
"""Samples of a :func:`delta_var` call from which its compiled loop runs while nothing in the
process has imported numba (:mod:`.se_kernel_rule`): one call's saving pays for numba's import
and the kernel's cached load (~0.4 s CPU) only there: numpy blocks 24.2 ms against the loop's
8.2–9.8 ms on the 142 846 grid samples of a 10⁶-sample helix (secost22, session 12, one
process, load 16), ~0.1 µs a sample."""
SAVED_PER_SAMPLE = 1.5e-7
"""CPU s per sample that :func:`_var_loop` saves against the numpy blocks below
:data:`COMPILED_MIN` (the rental of :mod:`.se_kernel_rule`): 0.15 µs measured on the grids of
2·10⁴ and 10⁵-sample helices (4065 samples 1.42 → 0.79 ms, 14 356 samples 3.50 → 1.33 ms;
session 13, one process, load 8)."""
ENABLED = True
"""False keeps every call on the numpy blocks (for measuring the two against each other)."""


@lazy_jit(error_model="numpy")
def _variances(p1, p2, p3, q1, q2, q3, r31, r32, r33, r41, r42, r43, rt1, rt2, rt3, same_tau,
               g00, g01, g02, g03, g04, g11, g12, g13, g14, g22, g23, g33, g44):  # pragma: no cover
    """The variances / σ² of κ, κ_s, τ, τ_s from the components of r′ (p), r″ (q), r‴ (r3),
    r⁗ (r4) and r‴_τ (rt; ignored when ``same_tau``: r3) and the Gram entries g_ab: arrays
    of a block (:func:`_var_block`, numpy) or one sample's scalars (:func:`_var_loop`, compiled).
    The gradients in the Frenet frame (module docstring), each scaled by a power of v or C so
    that its components are short products."""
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
    x3, y3, z3 = (t1 * r31 + t2 * r32 + t3 * r33, n1 * r31 + n2 * r32 + n3 * r33,
                  b1 * r31 + b2 * r32 + b3 * r33)
    x4, y4, z4 = (t1 * r41 + t2 * r42 + t3 * r43, n1 * r41 + n2 * r42 + n3 * r43,
                  b1 * r41 + b2 * r42 + b3 * r43)
    if same_tau:
        xt, yt, zt = x3, y3, z3
    else:
        xt, yt, zt = (t1 * rt1 + t2 * rt2 + t3 * rt3, n1 * rt1 + n2 * rt2 + n3 * rt3,
                      b1 * rt1 + b2 * rt2 + b3 * rt3)
    a2, w2, av = a * a, w * w, a * v
    qav = g00 * a2 - 2.0 * g01 * av + g11 * v2  # the form of (a, −v) on columns r′, r″
    iv2 = iv * iv
    iv4 = iv2 * iv2
    # κ = w/v²; v³∇: r′ (−2w, −a, 0), r″ (0, v, 0)
    var0 = (4.0 * g00 * w2 + qav) * (iv4 * iv2)
    # κ_s = y₃/v³ − 3aw/v⁴; v⁴∇: r′ (12aw/v − 3y₃, 3(a² − w²)/v − x₃, −az₃v/C),
    # r″ (−3w, −3a, z₃v²/C), r‴ (0, v, 0)
    al = 12.0 * a * w * iv - 3.0 * y3
    ga = 3.0 * (a2 - w2) * iv - x3
    zv = z3 * v * ic
    var1 = (g00 * al * al - 6.0 * g01 * al * w + 9.0 * g11 * w2
            + ga * (g00 * ga - 6.0 * g01 * a + 2.0 * g02 * v) + 9.0 * g11 * a2 + g22 * v2
            - 6.0 * g12 * av + zv * zv * qav) * (iv4 * iv4)
    # τ = z_τ/C; C²∇: r′ (−w z_τ, a z_τ, u), r″ (0, −v z_τ, −s), r‴_τ (0, 0, C), u = a y_τ − w x_τ,
    # s = v y_τ
    u = a * yt - w * xt
    sy = v * yt
    ic2 = ic * ic
    var2 = (zt * zt * (g00 * w2 + qav) + u * (g00 * u - 2.0 * g01 * sy) + g11 * sy * sy
            + 2.0 * cc * (g04 * u - g14 * sy) + g44 * cn2) * (ic2 * ic2)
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
    var3 = (g00 * tt * tt
            + m0 * (g00 * m0 + 2.0 * (g01 * m1 + g02 * m2)) + m1 * (g11 * m1 + 2.0 * g12 * m2)
            + g22 * m2 * m2
            + k0 * (g00 * k0 + 2.0 * (g01 * k1 + g02 * k2 + g03 * cn2))
            + k1 * (g11 * k1 + 2.0 * (g12 * k2 + g13 * cn2)) + k2 * (g22 * k2 + 2.0 * g23 * cn2)
            + g33 * cn2 * cn2) * (ic2 * ic2 * ic2 * iv2)
    return var0, var1, var2, var3


def _gram_entries(g):
    """(g00, g01, g02, g03, g04, g11, g12, g13, g14, g22, g23, g33, g44) of a (5, 5[, B]) Gram."""
    return (*g[0], *g[1, 1:], g[2, 2], g[2, 3], g[3, 3], g[4, 4])


def _var_block(d: Sequence[np.ndarray], gram: np.ndarray, sigma2: float, out: np.ndarray) -> None:
    """out (5, B) = σ²·var of κ, κ_s, τ, τ_s, speed; ``d`` five (B, 3) derivative columns;
    ``gram`` (5, 5) or (5, 5, B) (G_ab a scalar or a contiguous row of the B samples), by
    :func:`_variances` on the block's arrays (about 220 numpy operations)."""
    same_tau = d[4] is d[2]  # τ from κ_s's r‴: one copy, one projection
    (p1, p2, p3), (q1, q2, q3), r3, r4, *rest = (np.ascontiguousarray(c.T) for c in d[:4 if same_tau else 5])
    rt = r3 if same_tau else rest[0]
    var = _variances.py_func(p1, p2, p3, q1, q2, q3, *r3, *r4, *rt, same_tau, *_gram_entries(gram))
    for k, vk in enumerate(var):
        np.multiply(vk, sigma2, out=out[k])
    out[4] = sigma2 * gram[0, 0]  # ∇|r′| = T, |T| = 1


@lazy_jit(cache=True, error_model="numpy")
def _var_loop(d0, d1, d2, d3, d4, same_tau, gram, per_sample, sigma2, out):  # pragma: no cover
    """:func:`_var_block` of every sample as one compiled loop: ``d0``..``d4`` the (N, 3) columns,
    ``gram`` (5, 5, N) or (5, 5, 1) (``per_sample`` False), ``out`` (5, N)."""
    for i in range(d0.shape[0]):
        k = i if per_sample else 0
        g = gram[:, :, k]
        v0, v1, v2, v3 = _variances(
            d0[i, 0], d0[i, 1], d0[i, 2], d1[i, 0], d1[i, 1], d1[i, 2], d2[i, 0], d2[i, 1], d2[i, 2],
            d3[i, 0], d3[i, 1], d3[i, 2], d4[i, 0], d4[i, 1], d4[i, 2], same_tau,
            g[0, 0], g[0, 1], g[0, 2], g[0, 3], g[0, 4], g[1, 1], g[1, 2], g[1, 3], g[1, 4], g[2, 2],
            g[2, 3], g[3, 3], g[4, 4])
        out[0, i] = v0 * sigma2
        out[1, i] = v1 * sigma2
        out[2, i] = v2 * sigma2
        out[3, i] = v3 * sigma2
        out[4, i] = sigma2 * g[0, 0]


def same_views(cols: Sequence[np.ndarray], index: slice | np.ndarray) -> list[np.ndarray]:
    """``[c[index] for c in cols]``, an array repeated in ``cols`` (the same memory, shape and
    strides, e.g. two views of r‴ for κ_s and τ) indexed once and repeated as the same object
    (:func:`delta_var` then projects it once). Two columns are compared by identity, then by
    shape, strides and overlap, and only overlapping ones by their data address (reading it
    costs ~3 µs a column, more than the rest of the test)."""
    done: list[tuple[np.ndarray, np.ndarray]] = []
    out = []
    for c in cols:
        for src, res in done:
            if src is c or (src.shape == c.shape and src.strides == c.strides and src.dtype == c.dtype
                            and np.may_share_memory(src, c)
                            and src.__array_interface__["data"][0] == c.__array_interface__["data"][0]):
                out.append(res)
                break
        else:
            res = c[index]
            done.append((c, res))
            out.append(res)
    return out


def indexed_views(cols: Sequence[np.ndarray], index: slice | np.ndarray) -> list[np.ndarray]:
    """``[c[index] for c in cols]`` for columns already passed through :func:`same_views`: a
    repeated column is the same object there, so identity alone finds it (no address reads)."""
    out: list[np.ndarray] = []
    for k, c in enumerate(cols):
        for q in range(k):
            if cols[q] is c:
                out.append(out[q])
                break
        else:
            out.append(c[index])
    return out


def delta_var(d: np.ndarray | Sequence[np.ndarray], gram: np.ndarray, sigma: float,
              out: np.ndarray | None = None, deduped: bool = False) -> np.ndarray:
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
        deduped: ``d`` comes from :func:`same_views` (its repeated columns are one object), so
            the columns are taken as they are.
    """
    if isinstance(d, np.ndarray):
        cols = [d[:, k] for k in range(5)]
    else:
        cols = list(d) if deduped else same_views(d, slice(None))
    n = cols[0].shape[0]
    out = np.empty((5, n)) if out is None else out
    if n and ENABLED and se_kernel_rule.use_compiled(_var_loop, n, COMPILED_MIN, UNLOADED_MIN,
                                                         SAVED_PER_SAMPLE):
        g3 = np.asarray(gram, dtype=np.float64)
        _var_loop.compiled()(*cols, cols[4] is cols[2], g3 if g3.ndim == 3 else g3[:, :, None], g3.ndim == 3,
                             float(sigma) ** 2, out)
        return out
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for s in range(0, n, _BLOCK):
            e = min(n, s + _BLOCK)
            block = cols if e - s == n else indexed_views(cols, slice(s, e))
            _var_block(block, gram if gram.ndim == 2 else gram[:, :, s:e], float(sigma) ** 2, out[:, s:e])
    return out
