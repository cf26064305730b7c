"""Public entry point: trajectory → generalized signature S = [κ, κ_s, τ, τ_s] (+ speed).

:func:`describe` handles one trajectory without long gaps (short gaps are filled by PCHIP and
flagged ``filled``; lost samples at either end are trimmed); :func:`describe_segments` applies
the whole gap policy (split at long gaps) and describes each segment.

Estimators:

- ``polyfit`` (default): local polynomial fits against the real timestamps, window and degree
  per derivative order chosen from the estimated noise level
  (:func:`signature.estimation.noise.choose_windows`) unless given (τ then uses its own
  third-derivative window, chosen along the binormal; ``params['tau_half_width']``). Every
  sample is described (``lost_start = lost_end = 0``); the
  first and last m samples come from shifted windows and are flagged ``edge``; with the default
  window choice their κ, τ (and κ_s, τ_s) use the measured-MSE edge fits of the 2nd–4th
  derivatives (``params['curvature_edge']``, ``edge_half_widths``), their frame the main fit's.
  ``start`` is the
  fitted position at the first sample, ``speed`` = |r'| of the fit.
- ``joint``: the joint-invariant stencils of docs/estimation.md, joint on the raw samples, after
  merging stationary/duplicate samples (closer than min(max(3σ_p, 1e-9·extent), 0.1 × median
  chord)); 3 (merged)
  samples are lost at each end; ``extras['ds']`` holds the curvature-corrected arc length
  between consecutive described samples, ``extras['source_index']`` their source indices.

Both put the described positions in ``extras['xyz']`` (M, 3) (polyfit: the fitted positions;
joint: the merged samples) and the discrete turning angle of the samples in
``extras['turning_angle']`` (rad). Under noise the first and last m polyfit samples are
extrapolations (flag ``edge``): their κ, τ and the start frame are much noisier than the interior.

Pose: ``start``/``frame`` are the estimated position and Frenet frame [T N B] at the first
described sample (``params['pose'] = 'frenet'``) — what a pure estimator can say. Exact on clean
data, but under noise the frame is an end-of-window extrapolation and can be badly off (N, B
flipped), so a reproduction from it has the right shape in the wrong orientation. For a faithful
describe → reproduce use :func:`reproduce.pose.with_fitted_pose`, which fits the pose whose
reproduction best retraces ``extras['xyz']`` (the ``trajsig describe`` and pipeline default).

Standard errors: every signature carries ``kappa_se`` … ``speed_se`` (delta method on the fits'
linear weights plus a local bias estimate for κ and τ, :mod:`signature.estimation.uncertainty`;
joint: :func:`signature.estimation.joint.joint_se`); docs/estimation.md.

Degenerate cases (§3): τ and τ_s are NaN (flag ``tau_undefined``) where κ = 0 (to 1e-9/extent)
or where τ's standard error exceeds ``max_rel_se`` × √(κ² + τ²) (the curvature-noise floor now
only picks the start frame and where a signed κ may flip); ``stop`` samples (speed below the
noise-level speed) have all four channels NaN (their arc length is ≈ 0, so a reproduction
can step over them); ``corner`` flags a turn of more than 0.5 rad per sample.
``sign_continuous=True`` gives a signed κ through inflections. If the Frenet frame is undefined
at the first sample (κ ≈ 0 there), ``frame`` uses the tangent there and the normal of the first
sample where it is defined, made orthogonal to that tangent; on an entirely straight trajectory
N is the world axis least aligned with T, made orthogonal to it.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.estimation import degenerate as dg
from trajsig.signature.estimation import short_pass
from trajsig.signature.estimation.bias_term import TAU_BIAS_MARGIN
from trajsig.signature.estimation.describe_common import (
    KAPPA_FLOOR_FACTOR,
    MIN_SAMPLES,
    _first_frame,
    _masked_se,
)
from trajsig.signature.estimation.describe_joint import _describe_joint
from trajsig.signature.estimation.noise import choose_windows, extent, finite_median, noise_sigma
from trajsig.signature.estimation.options import MAX_REL_SE, Estimator
from trajsig.signature.estimation.polyfit import (
    MAX_DERIV,
    Invariants,
    fit_at,
    fit_columns,
    invariants,
    is_uniform,
    uniform_weights,
)
from trajsig.signature.estimation.tau_smoothing import smoothed_torsion
from trajsig.signature.estimation.uncertainty import standard_errors
from trajsig.signature.estimation.weight_store import shared_weights
from trajsig.signature.gaps import FILLED, fill_short_gaps, split_segments, true_runs
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

STOP_FACTOR = 3.0
"""A stop is a speed below this × the speed noise level ..."""
STOP_RELATIVE = 1e-3
"""... or below this × the median speed."""
STANDARD_ERRORS = True
"""False skips the polyfit standard errors (then NaN, and every τ is dropped): only for measuring
their cost (bench/bench_uncertainty.py)."""
BIAS_FACTOR = 1.0
"""The local squared-bias estimates of κ and τ
(:func:`~signature.estimation.bias_term.projected_bias2`) enter their variances times this."""
FRAME_MIN_RELATIVE_SPEED = 0.1
"""The stored Frenet frame is that of the first sample moving at least this × the median speed."""


def _prepare(traj: Trajectory, max_gap: int) -> tuple[Trajectory, int, int]:
    """Fill short gaps, trim lost ends; error on a long gap. Returns (traj, trimmed start, end)."""
    if len(traj) == 0 or traj.n_valid == 0:
        raise InputError("trajectory has no valid samples (all positions are NaN)")
    if traj.n_valid == len(traj):  # nothing lost: no copies
        if len(traj) < MIN_SAMPLES:
            raise TooShortError(
                f"trajectory has {len(traj)} valid samples; a signature needs at least {MIN_SAMPLES}"
            )
        return traj, 0, 0
    filled = fill_short_gaps(traj, max_gap)
    valid = filled.valid
    first = int(np.argmax(valid))
    last = len(valid) - int(np.argmax(valid[::-1]))
    inner = filled.slice(first, last)
    runs = true_runs(~inner.valid)
    if runs.size:
        a, b = (int(v) for v in runs[0])
        raise InputError(
            f"trajectory has a gap of {b - a} lost samples at t = {inner.t[a]:g} s (longer than "
            f"max_gap = {max_gap}); describe its segments separately (describe_segments)"
        )
    if len(inner) < MIN_SAMPLES:
        raise TooShortError(
            f"trajectory has {len(inner)} valid samples; a signature needs at least {MIN_SAMPLES}"
        )
    return inner, first, len(traj) - last


def _window_arg(window: int | Sequence[int] | None, degree: int | Sequence[int] | None,
                n: int) -> tuple[tuple[int, ...] | None, tuple[int, ...] | None]:
    def per(v: int | Sequence[int] | None, name: str) -> tuple[int, ...] | None:
        if v is None:
            return None
        vals = (int(v),) * (MAX_DERIV + 1) if np.isscalar(v) else tuple(int(x) for x in v)
        if len(vals) != MAX_DERIV + 1:
            raise InputError(f"{name} needs 1 or {MAX_DERIV + 1} values, got {len(vals)}")
        return vals

    w = per(window, "window")
    p = per(degree, "degree")
    if w is not None:
        for x in w:
            if x % 2 == 0 or x < 3:
                raise InputError(f"window must be an odd number of samples >= 3, got {x}")
            if x > n:
                raise TooShortError(f"window of {x} samples is longer than the {n}-sample trajectory")
    if p is not None:
        for x in p:
            if x < MAX_DERIV:
                raise InputError(f"degree must be >= {MAX_DERIV} (τ_s needs 4th derivatives), got {x}")
    return w, p


def _curvature_edge(t: np.ndarray, xyz: np.ndarray, d: np.ndarray, d3_tau: np.ndarray | None,
                    inv: Invariants, m2: int, edge: tuple[int, int]
                    ) -> tuple[Invariants, np.ndarray, np.ndarray]:
    """κ, κ_s, τ, τ_s (and |r′×r″|) of the first and last ``m2`` samples recomputed with the
    r″ of the edge fit ``edge`` = (m_e, p_e) (:attr:`WindowChoice.curvature_edge`); the frames
    keep the main fit. ``d`` (N, 5, 3) derivatives, ``d3_tau`` (N, 3) the separate r‴ for τ.
    Also returns the recomputed samples (k,) and their edge r″ (k, 3)."""
    n = t.shape[0]
    me, pe = edge
    at = np.unique(np.concatenate([np.arange(min(m2, n)), np.arange(max(n - m2, 0), n)]))
    centres = np.clip(at, me, n - 1 - me)
    de = np.array(d[at])
    de[:, 2] = fit_at(t, xyz - xyz[0], centres, at, me, pe, 2)[:, 2]
    ie = invariants(de)
    tau_e = ie.tau
    if d3_tau is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            tau_e = np.einsum("ij,ij->i", ie.frames[:, :, 2], d3_tau[at]) / ie.binormal_norm
    out = {}
    for name, val in (("kappa", ie.kappa), ("kappa_s", ie.kappa_s), ("tau", tau_e), ("tau_s", ie.tau_s),
                      ("binormal_norm", ie.binormal_norm)):
        a = np.array(getattr(inv, name))
        a[at] = val
        out[name] = a
    return dataclasses.replace(inv, **out), at, de[:, 2]


def _polyfit_se(t: np.ndarray, xyz: np.ndarray, se_d: list[np.ndarray], se_specs: list, inv: Invariants,
                sigma: float, tau_bias: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(N, 5) standard errors: delta method plus the local bias estimates of κ and τ; ``se_d``
    the five (N, 3) derivative columns of :func:`~signature.estimation.uncertainty.invariant_var`;
    with ``tau_bias`` also τ's squared-bias part (N,)
    (:func:`~signature.estimation.uncertainty.standard_errors`, ``bias_channel`` 2)."""
    bias = [(0, inv.frames[:, :, 1], inv.speed**2, se_specs[1], 0.0),
            (2, inv.frames[:, :, 2], inv.binormal_norm, se_specs[4], TAU_BIAS_MARGIN)]
    return standard_errors(t, xyz, se_d, se_specs, bias, sigma, BIAS_FACTOR,
                           bias_channel=2 if tau_bias else None)


def _polyfit_windows(t: np.ndarray, xyz: np.ndarray, w: tuple[int, ...] | None,
                     p: tuple[int, ...] | None, sigma: float,
                     ) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, int] | None,
                                list[tuple[int, int]], tuple[int, int]]:
    """The local-fit windows of :func:`_describe_polyfit`: given, or chosen by least MSE.

    Parameters
    ----------
    t : (N,) sample times (s). xyz : (N, 3) positions (L).
    w, p : window lengths (samples) and degrees per derivative order 0..4 (:func:`_window_arg`), or None.
    sigma : position-noise level σ_p (L).

    Returns
    -------
    half_widths, degrees : per derivative order 0..4 (samples, polynomial degree).
    tau_mp : (half-width, degree) of τ's own third-derivative fit, or None (same as order 3).
    edge_mp : (half-width, degree) of the edge fits per order.
    curvature_edge : (half-width, degree) of the curvature edge fit; (0, 0) when not used.
    """
    tau_mp: tuple[int, int] | None = None
    edge_mp: list[tuple[int, int]] | None = None
    curv_edge = (0, 0)
    if w is None:
        if p is not None:  # the requested degree per order, windows chosen for it
            by_p = {pp: choose_windows(t, xyz, sigma, degrees=(pp,)).half_widths for pp in set(p)}
            ms_t, ps_t = tuple(by_p[pp][j] for j, pp in enumerate(p)), p
        else:
            choice = choose_windows(t, xyz, sigma)
            ms_t, ps_t = choice.half_widths, choice.degrees
            if choice.tau_half_width:
                tau_mp = (choice.tau_half_width, choice.tau_degree)
            if choice.edge_half_widths:
                edge_mp = list(zip(choice.edge_half_widths, choice.edge_degrees, strict=True))
            curv_edge = choice.curvature_edge
    else:
        ms_t = tuple((x - 1) // 2 for x in w)
        ps_t = p if p is not None else tuple(min(6, x - 1) for x in w)
        for x, pp in zip(w, ps_t, strict=True):
            if x < pp + 1:
                raise InputError(f"window of {x} samples is too short for degree {pp}")
    if edge_mp is None:
        edge_mp = list(zip(ms_t, ps_t, strict=True))
    return ms_t, ps_t, tau_mp, edge_mp, curv_edge


def _fits_invariants(t: np.ndarray, xyz: np.ndarray, specs: list[tuple[int, ...]], separate_tau: bool,
                     curv_edge: tuple[int, int], m2: int, automatic: bool
                     ) -> tuple[np.ndarray, Invariants, np.ndarray | None, np.ndarray | None]:
    """The fit columns (N, K, 3) of ``specs``, their invariants (τ from column 5 when
    ``separate_tau``; the first and last ``m2`` samples' κ, τ with the curvature edge fit
    ``curv_edge`` when it is not (0, 0)), and the refitted samples (k,) with their edge r″ (k, 3)
    (None without the refit). Short uniform-time trajectories with the ``automatic`` windows:
    :mod:`.short_pass` (compiled or numpy, the same bits)."""
    if automatic and is_uniform(t):
        res = short_pass.fits_and_invariants(t, xyz, specs, separate_tau, curv_edge, m2)
        if res is not None:
            return res
    cols = fit_columns(t, xyz, specs)
    d = cols[:, :MAX_DERIV + 1]
    inv = invariants(d)
    if separate_tau:
        # τ from its own third-derivative estimate (window chosen along B): τ = (c·r''')/|c|²
        with np.errstate(divide="ignore", invalid="ignore"):
            tau_sep = np.einsum("ij,ij->i", inv.frames[:, :, 2], cols[:, MAX_DERIV + 1]) / inv.binormal_norm
        inv = dataclasses.replace(inv, tau=tau_sep)
    at_e = d2_e = None
    if curv_edge[0]:
        inv, at_e, d2_e = _curvature_edge(t, xyz, d, cols[:, MAX_DERIV + 1] if separate_tau else None,
                                          inv, m2, curv_edge)
    return cols, inv, at_e, d2_e


def _describe_polyfit(traj: Trajectory, window, degree, sign_cont: bool,
                      sigma: float | None, max_rel_se: float) -> dict[str, Any]:
    t, xyz = traj.t, traj.xyz
    n = len(traj)
    w, p = _window_arg(window, degree, n)
    if sigma is None:
        sigma = noise_sigma(xyz, t=t)
    ms_t, ps_t, tau_mp, edge_mp, curv_edge = _polyfit_windows(t, xyz, w, p, sigma)
    specs: list[tuple[int, ...]] = [(m, pp, j, *edge_mp[j])
                                   for j, (m, pp) in enumerate(zip(ms_t, ps_t, strict=True))]
    separate_tau = tau_mp is not None and tau_mp != (ms_t[3], ps_t[3])
    if separate_tau:
        specs.append((tau_mp[0], tau_mp[1], 3, *edge_mp[3]))
    if not separate_tau:
        tau_mp = (ms_t[3], ps_t[3])
    cols, inv, at_e, d2_e = _fits_invariants(t, xyz, specs, separate_tau, curv_edge, ms_t[2],
                                             w is None and p is None)
    d = cols[:, :MAX_DERIV + 1]
    se_specs = [specs[1], specs[2], specs[3], specs[4], specs[5] if separate_tau else specs[3]]
    # the five columns of the standard errors: views of the fits (r″ copied where the curvature
    # edge fit replaces it)
    se_d = [d[:, 1], d[:, 2], d[:, 3], d[:, 4], cols[:, MAX_DERIV + 1] if separate_tau else d[:, 3]]
    if at_e is not None:
        se_specs[1] = (ms_t[2], ps_t[2], 2, *curv_edge)
        se_d[1] = np.array(d[:, 2])
        se_d[1][at_e] = d2_e
    smooth_tau = w is None and p is None  # automatic windows: τ smoothed by precision
    b2_tau = None
    if not STANDARD_ERRORS:
        se = np.full((5, n), np.nan).T  # the layout of standard_errors
    elif smooth_tau:
        se, b2_tau = _polyfit_se(t, xyz, se_d, se_specs, inv, float(sigma), tau_bias=True)
    else:
        se = _polyfit_se(t, xyz, se_d, se_specs, inv, float(sigma))
    del se_d
    tau_smooth = 0
    if b2_tau is not None:  # (tau_smoothing, in place): τ's bias part is the square root of its b2
        tau_smooth = smoothed_torsion(inv.tau, se[:, 2], np.sqrt(b2_tau, out=b2_tau), se_specs[4], max(ms_t))
        del b2_tau
    fitted = np.array(d[:, 0])  # the fitted positions; the other fit columns are no longer needed
    del cols, d
    dt = finite_median(np.diff(t))
    gains = np.array([np.linalg.norm(uniform_weights(m, pp, MAX_DERIV)[m][j]) / (m * dt) ** j
                      for j, (m, pp) in enumerate(zip(ms_t, ps_t, strict=True))])
    speed = inv.speed
    ext = extent(xyz)
    # the median speed by one partition when every speed is finite (the same value as np.median's
    # and np.nanmedian's there, finite_median), else numpy's
    finite_speed = bool(np.isfinite(speed).all())
    median_speed = finite_median(speed) if finite_speed else float(np.median(speed))
    v_floor = max(STOP_FACTOR * sigma * gains[1], STOP_RELATIVE * median_speed)
    stop = dg.stop_flags(speed, v_floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa_floor = KAPPA_FLOOR_FACTOR * np.sqrt(2.0) * sigma * gains[2] / speed**2
    kappa_floor = np.maximum(np.nan_to_num(kappa_floor, nan=np.inf), 1e-9 / max(ext, 1e-300))
    weak = dg.tau_undefined(inv.kappa, kappa_floor) | stop  # frame and sign choice only
    undefined = dg.tau_uncertain(inv.kappa, inv.tau, se[:, 2], max_rel_se, 1e-9 / max(ext, 1e-300)) | stop
    kappa, kappa_s = inv.kappa, inv.kappa_s
    sign = np.ones(n)
    if sign_cont:
        kappa, kappa_s, sign = dg.sign_continuous(kappa, kappa_s, inv.frames[:, :, 2], ~weak)
    tau, tau_s = dg.mask_torsion(inv.tau, inv.tau_s, undefined)
    kappa = np.where(stop, np.nan, kappa)
    kappa_s = np.where(stop, np.nan, kappa_s)
    ses = _masked_se(se, kappa, kappa_s, tau, tau_s, speed)
    # the frame's tangent is taken where the hand clearly moves: at rest or while it only
    # creeps off, the fitted tangent is dominated by noise and by the window reaching past the stop
    moving = ~stop & (speed >= FRAME_MIN_RELATIVE_SPEED * (median_speed if finite_speed
                                                          else float(np.nanmedian(speed))))
    frame = _first_frame(inv.frames, ~weak & moving, sign, moving=moving)
    ds = dg.sample_spacing(t, speed)
    mbig = max(ms_t)
    edge = np.zeros(n, dtype=bool)
    edge[:mbig] = True
    edge[n - mbig:] = True
    params = {
        "half_widths": list(ms_t), "degrees": list(ps_t), "window": 2 * ms_t[2] + 1,
        "degree": int(ps_t[2]), "tau_half_width": int(tau_mp[0]), "tau_degree": int(tau_mp[1]),
        "tau_smoothing_half_width": int(tau_smooth),
        "noise_sigma": float(sigma), "uniform_time": bool(is_uniform(t)),
        "kappa_floor_factor": KAPPA_FLOOR_FACTOR, "stop_speed": float(v_floor),
        "max_rel_se": float(max_rel_se),
        "edge_half_widths": [int(a) for a, _ in edge_mp], "edge_degrees": [int(b) for _, b in edge_mp],
        "curvature_edge": [int(curv_edge[0]), int(curv_edge[1])],
    }
    return {
        "t": t, "kappa": kappa, "kappa_s": kappa_s, "tau": tau, "tau_s": tau_s, "speed": speed,
        "start": fitted[0], "frame": frame, "lost_start": 0, "lost_end": 0, "params": params, **ses,
        "flags": {"edge": edge, "tau_undefined": undefined, "stop": stop,
                  "corner": dg.corner_flags(kappa, ds)},
        "extras": {"turning_angle": dg.turning_angles(xyz), "xyz": fitted}, "keep": np.arange(n),
    }


def describe(traj: Trajectory, estimator: str = "polyfit", *, window: int | Sequence[int] | None = None,
             degree: int | Sequence[int] | None = None, sign_continuous: bool = False,
             max_gap: int = 3, noise: float | None = None, units: str = "m",
             max_rel_se: float = MAX_REL_SE) -> Signature:
    """Signature of a trajectory without long gaps.

    ``start``/``frame`` are the Frenet pose at the first sample (module docstring);
    :func:`reproduce.pose.with_fitted_pose` gives the faithful pose.

    Args:
        traj: N samples; gaps of up to ``max_gap`` lost samples are filled (PCHIP in time, flag
            ``filled``), lost samples at the ends are trimmed (``params['trimmed_start']``...).
        estimator: ``polyfit`` (default) or ``joint``.
        window: polyfit window length in samples (odd, 2m+1), one value or one per derivative
            order 0..4; None chooses it from the noise level.
        degree: polyfit degree (≥ 4), one value or one per order; None chooses it with the
            window (or 6, capped at window − 1, when only the window is given).
        sign_continuous: signed κ continuous through inflections (§3).
        max_gap: longest run of lost samples filled instead of raising.
        noise: position-noise σ_p (L) if known; estimated otherwise.
        max_rel_se: τ and τ_s are NaN (flag ``tau_undefined``) where the standard error of τ
            exceeds this × √(κ² + τ²) (:func:`signature.estimation.degenerate.tau_uncertain`);
            ``inf`` keeps every τ that is defined at all.

    Raises:
        InputError: all NaN, a gap longer than ``max_gap``, bad parameters.
        TooShortError: fewer than 7 valid samples.
    """
    try:
        estimator = Estimator(estimator).value  # a plain str in the signature
    except ValueError:
        raise InputError(f"unknown estimator {estimator!r} (choose from {', '.join(Estimator)})") from None
    if not (max_rel_se > 0):
        raise InputError(f"max_rel_se must be a positive number, got {max_rel_se}")
    if noise is not None and not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be a non-negative number, got {noise}")
    inner, trim0, trim1 = _prepare(traj, max_gap)
    if estimator == "polyfit":
        # non-uniform times: each fit's weights once, shared by the estimates and the standard errors
        with shared_weights(inner.t) if not is_uniform(inner.t) else contextlib.nullcontext():
            out = _describe_polyfit(inner, window, degree, sign_continuous, noise, max_rel_se)
    else:
        if window is not None or degree is not None:
            raise InputError("window and degree apply to the polyfit estimator only")
        out = _describe_joint(inner, sign_continuous, noise, max_rel_se)
    keep = out.pop("keep")
    filled = inner.columns.get(FILLED)
    flags = dict(out.pop("flags"))
    if filled is not None:
        flags["filled"] = filled[keep] > 0.5
    params = dict(out.pop("params"))
    params.update({"estimator": estimator, "sign_continuous": bool(sign_continuous), "pose": "frenet",
                   "max_gap": int(max_gap), "trimmed_start": int(trim0), "trimmed_end": int(trim1),
                   "source_start": int(trim0), "n_source": len(traj),
                   "n_filled": int(np.count_nonzero(filled)) if filled is not None else 0})
    return Signature(estimator=estimator, params=params, flags=flags, units=units, **out)


def describe_segments(traj: Trajectory, estimator: str = "polyfit", *, max_gap: int = 3,
                      min_samples: int = MIN_SAMPLES, **kwargs: Any) -> list[Signature]:
    """Apply the gap policy and describe each segment (in time order).

    Segments with fewer than ``min_samples`` valid samples are skipped; each signature's
    ``params['source_start']`` is the index of its first sample in ``traj``. Raises
    :class:`TooShortError` if no segment is long enough, InputError if all samples are NaN.
    """
    if len(traj) == 0 or traj.n_valid == 0:
        raise InputError("trajectory has no valid samples (all positions are NaN)")
    segs = split_segments(traj, max_gap, min_samples=max(min_samples, MIN_SAMPLES))
    if not segs:
        raise TooShortError(
            f"no segment of the trajectory has {max(min_samples, MIN_SAMPLES)} valid samples "
            f"between gaps longer than max_gap = {max_gap}"
        )
    out = []
    for k, seg in enumerate(segs):
        sig = describe(seg.traj, estimator, max_gap=max_gap, **kwargs)
        params = dict(sig.params)
        params.update({"source_start": seg.start, "source_stop": seg.stop, "segment": k,
                       "n_segments": len(segs), "n_source": len(traj)})
        out.append(sig.replace(params=params))
    return out
