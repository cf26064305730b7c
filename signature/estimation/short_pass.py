"""describe()'s fits and invariants of a short uniform-time trajectory (issue 16): the local-fit
columns of the chosen windows, κ, κ_s, τ, τ_s, speed and frames, τ from its own r‴ fit and the
curvature edge refit, as one compiled call (:func:`short_kernel.short_fits_kernel`) or as the
same sums in numpy (:func:`_numpy_pass`, ~40 numpy calls).

Both sum every fit tap by tap in the taps' order, from the first tap, with the weights of
:func:`polyfit.uniform_table` (numpy reductions along a non-contiguous axis add in order), and
both evaluate the invariants by :func:`polyfit._invariants_block`'s expressions, so they give
the same bits: the process's ski-rental state (:mod:`.short_path`) changes the cost of a call,
never its values. Against :func:`polyfit.fit_columns` (BLAS products over zero-padded taps) and
:func:`polyfit.fit_at` (the curvature edge refit against the real times), which serve every other
call, the fits agree to rounding.

Served: uniform times, the automatic windows, more than 2R+1 (the widest window table) and at
most :data:`MAX_SAMPLES` samples. Whether the compiled kernel runs is :mod:`.short_path`'s rule
over the window choice's kernels and this one (:func:`use_compiled`); the numpy pass books
:data:`SAVED_FRACTION` of its time.
"""

from __future__ import annotations

import dataclasses
import time
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation.polyfit import (
    MAX_DERIV,
    Invariants,
    Spec,
    invariants,
    span,
    uniform_table,
    uniform_weights,
)
from trajsig.signature.estimation.short_kernel import KERNELS, short_fits_kernel
from trajsig.signature.estimation.window_choice import SHORT_KERNELS

MAX_SAMPLES = 500
"""Longest trajectory served here (a sign or gesture is 30–200 samples). The numpy pass sums
tap by tap (~2m+1 passes over the samples per column), which beyond a few hundred samples costs
more than :func:`polyfit.fit_columns`'s BLAS products; the compiled kernel stays within the same
range so that both modes give the same bits."""
SAVED_FRACTION = 0.75
"""Share of the numpy pass's time that the compiled kernel saves: 0.84 / 0.85 / 0.83 / 0.82 at
30 / 50 / 100 / 200 samples (bench/bench_short_kernel.py part 1, session 13, load 11; 0.83–0.86
from 30 to 500 samples in a stage timing at load 7); the value is below them."""
ALL_KERNELS = SHORT_KERNELS + KERNELS
"""The window choice's kernels and this pass's: one ski-rental rule (:func:`short_path.use_compiled`)."""

Result = tuple[np.ndarray, Invariants, np.ndarray | None, np.ndarray | None]
"""(fit columns (N, K, 3), invariants, refitted edge samples (k,) or None, their edge r″ (k, 3) or None)."""


def use_compiled(samples: int) -> bool:
    """Whether a call of ``samples`` samples runs the compiled kernel (:func:`short_path.use_compiled`
    over :data:`ALL_KERNELS`)."""
    return short_path.use_compiled(ALL_KERNELS, samples)


@lru_cache(maxsize=256)
def _order2_rows(m: int, p: int) -> np.ndarray:
    """(2m+1, 2m+1) unscaled second-derivative rows of :func:`polyfit.uniform_weights` (cached,
    contiguous, read-only)."""
    out = np.ascontiguousarray(uniform_weights(m, p, MAX_DERIV)[:, 2, :])
    out.setflags(write=False)
    return out


@dataclasses.dataclass
class _Inputs:
    """What both passes read: ``x`` (3, N) positions relative to ``origin`` (3,); ``main``,
    ``edge`` (2R+1, K, 2R+1) the weight table; ``half`` (K,) the main half-widths, ``scale_main``,
    ``scale_edge`` (K,) (m·Δt)^j, (m_e·Δt)^j; ``at`` (k,) the refitted samples, ``edge_w``
    (2m_e+1, 2m_e+1) the curvature edge fit's order-2 rows, ``edge_m`` its m_e (0: none),
    ``edge_scale`` (m_e·Δt)²."""

    x: np.ndarray
    origin: np.ndarray
    main: np.ndarray
    edge: np.ndarray
    half: np.ndarray
    scale_main: np.ndarray
    scale_edge: np.ndarray
    at: np.ndarray
    edge_w: np.ndarray
    edge_m: int
    edge_scale: float
    tau_col: int


def _inputs(t: np.ndarray, xyz: np.ndarray, specs: list[Spec], separate_tau: bool,
            curv_edge: tuple[int, int], m2: int) -> _Inputs | None:
    n = t.shape[0]
    cols = tuple(tuple(int(v) for v in s) for s in specs)
    if n > MAX_SAMPLES or n <= 2 * span(cols) + 1:
        return None
    main, edge = uniform_table(cols)
    dt = (t[-1] - t[0]) / (n - 1)
    me, pe = curv_edge
    origin = xyz[0].copy()
    at = (np.unique(np.concatenate([np.arange(min(m2, n)), np.arange(max(n - m2, 0), n)])) if me
          else np.zeros(0, dtype=np.int64))
    return _Inputs(
        np.ascontiguousarray((xyz - origin).T), origin, main, edge,
        np.array([s[0] for s in cols], dtype=np.int64),
        np.array([(s[0] * dt) ** s[2] for s in cols]),
        np.array([((s[3] if len(s) >= 5 else s[0]) * dt) ** s[2] for s in cols]),
        at, _order2_rows(me, pe) if me else np.zeros((1, 1)), int(me),
        float((me * dt) ** 2) if me else 1.0, MAX_DERIV + 1 if separate_tau else -1)


def fits_and_invariants(t: np.ndarray, xyz: np.ndarray, specs: list[Spec], separate_tau: bool,
                        curv_edge: tuple[int, int], m2: int) -> Result | None:
    """The fit columns and invariants of :func:`describe._fits_invariants` for a short
    uniform-time trajectory, or None when it is not served here (module docstring).

    Parameters
    ----------
    t : (N,) uniform sample times (s). xyz : (N, 3) finite positions (L).
    specs : the columns (m, p, j, m_e, p_e) (:data:`polyfit.Spec`): orders 0..4, then τ's own
        r‴ when ``separate_tau``.
    curv_edge : (m_e, p_e) of the curvature edge fit; (0, 0): none.
    m2 : samples refitted at each end with it (the main r″ fit's half-width).
    """
    inp = _inputs(t, xyz, specs, separate_tau, curv_edge, m2)
    if inp is None:
        return None
    if use_compiled(t.shape[0]):
        return _compiled_pass(inp)
    start = time.perf_counter()
    out = _numpy_pass(inp)
    short_path.charge(time.perf_counter() - start, t.shape[0], share=SAVED_FRACTION)
    return out


def _compiled_pass(inp: _Inputs) -> Result:
    n = inp.x.shape[1]
    k = inp.at.size
    out = np.empty((inp.half.size, 3, n))
    inv = np.empty((6, n))
    frames = np.empty((3, 3, n))
    d2 = np.empty((k, 3))
    short_fits_kernel.compiled()(
        inp.x, inp.origin, inp.main, inp.edge, inp.half, inp.scale_main, inp.scale_edge,
        int(inp.half.max()), inp.tau_col, inp.edge_w, inp.edge_m, inp.edge_scale, out, inv, frames,
        inp.at, d2, np.empty((6, k)), np.empty((3, 3, k)))
    res = Invariants(inv[0], inv[1], inv[2], inv[3], inv[4], frames.transpose(2, 0, 1), inv[5])
    return out.transpose(2, 0, 1), res, (inp.at if inp.edge_m else None), (d2 if inp.edge_m else None)


def _numpy_pass(inp: _Inputs) -> Result:
    """:func:`short_kernel.short_fits_kernel` in numpy: the same operations in the same order
    (each sum a reduction of its products, laid out C-contiguous, over their first axis: numpy
    adds along a non-contiguous axis in order, pairwise only along the contiguous one)."""
    x = inp.x
    n = x.shape[1]
    r = (inp.main.shape[0] - 1) // 2
    width = 2 * r + 1
    big = int(inp.half.max())
    cnt = n - 2 * big
    out = np.empty((inp.half.size, 3, n))
    for k, m in enumerate(inp.half.tolist()):
        taps = inp.main[r, k, r - m:r + m + 1] / inp.scale_main[k]
        win = sliding_window_view(x, 2 * m + 1, axis=1)[:, big - m:big - m + cnt]  # (3, cnt, 2m+1)
        prod = np.multiply(taps[:, None, None], np.moveaxis(win, 2, 0), order="C")  # (2m+1, 3, cnt)
        np.add.reduce(prod, axis=0, out=out[k, :, big:big + cnt])
    head = np.arange(big)
    for rows, x0, dest in ((head, 0, head), (2 * r - head, n - width, n - 1 - head)):
        w = inp.main[rows] / inp.scale_main[None, :, None] + inp.edge[rows] / inp.scale_edge[None, :, None]
        prod = np.multiply(np.moveaxis(w, 2, 0)[..., None], x[:, x0:x0 + width].T[:, None, None, :],
                           order="C")  # (ℓ, i, k, c)
        out[:, :, dest] = np.add.reduce(prod, axis=0).transpose(1, 2, 0)
    out[0] += inp.origin[:, None]
    cols = out.transpose(2, 0, 1)
    d = cols[:, :MAX_DERIV + 1]
    inv = invariants(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        if inp.tau_col >= 0:
            tau = np.einsum("ij,ij->i", inv.frames[:, :, 2], cols[:, inp.tau_col]) / inv.binormal_norm
            inv = dataclasses.replace(inv, tau=tau)
        if not inp.edge_m:
            return cols, inv, None, None
        me, at = inp.edge_m, inp.at
        centres = np.clip(at, me, n - 1 - me)
        w = inp.edge_w[at - centres + me] / inp.edge_scale  # (k, 2m_e+1)
        win = x[:, (centres - me)[:, None] + np.arange(2 * me + 1)[None, :]]  # (3, k, 2m_e+1)
        prod = np.multiply(w.T[:, :, None], np.moveaxis(win, 2, 0).transpose(0, 2, 1), order="C")
        d2 = np.add.reduce(prod, axis=0)  # (k, 3)
        de = np.array(d[at])
        de[:, 2] = d2
        ie = invariants(de)
        tau_e = (np.einsum("ij,ij->i", ie.frames[:, :, 2], cols[at, inp.tau_col]) / ie.binormal_norm
                 if inp.tau_col >= 0 else ie.tau)
    repl = {}
    for name, val in (("kappa", ie.kappa), ("kappa_s", ie.kappa_s), ("tau", tau_e), ("tau_s", ie.tau_s),
                      ("binormal_norm", ie.binormal_norm)):
        a = np.array(getattr(inv, name))
        a[at] = val
        repl[name] = a
    return cols, dataclasses.replace(inv, **repl), at, d2
