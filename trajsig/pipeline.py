"""The staged end-to-end pipeline: track → smooth → describe → reproduce → compare, with Rerun.

Each stage is a plain function of frozen inputs (``track_stage``, ``smooth_stage``,
``describe_stage``, ``reproduce_stage``, ``compare_stage``); :func:`run_pipeline` chains them for
a stereo recording, :func:`process_trajectory` for an already tracked trajectory. Outputs go to a
directory that appears only when everything is written (staged in a hidden sibling and renamed):

``traj.csv`` tracked trajectory · ``smooth.csv`` smoothed · ``sig.npz`` signature · ``rep.csv``
primary reproduction · ``rep_<variant>.csv`` further variants · ``report.json`` figures ·
``run.rrd`` Rerun recording (or ``--rrd``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from trajsig import __version__
from trajsig._fileio import commit_staging_dir, make_staging_dir, remove_stale_partials
from trajsig.calibration.rig import StereoRig
from trajsig.signature.errors import InputError
from trajsig.signature.signature_io import save_signature
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

REPORT_SCHEMA = "trajsig.report/1"
SMOOTHING_METHODS = ("moving-average", "wavelet", "none")
GAP_POLICIES = ("fill", "longest")
POSES = ("fitted", "frenet")
SMOOTHING_DEFAULTS: dict[str, dict[str, Any]] = {"wavelet": {"levels": (1,)}, "moving-average": {"span": 3},
                                                 "none": {}}


# --------------------------------------------------------------------------------------------
# Configuration and results
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PipelineConfig:
    """What the pipeline does after tracking.

    Attributes:
        smoothing: ``wavelet`` (default), ``moving-average`` (adaptive, the paper's) or ``none``.
        smoothing_options: keyword options of the smoother; None = :data:`SMOOTHING_DEFAULTS`
            (wavelet thresholding of the finest detail level only; moving average over 3
            samples). Light on purpose: the polyfit estimator already fits over windows chosen
            from the noise level, and heavier pre-smoothing flattens the curve (on the demo a
            span-7 moving average makes the 3-D error 4× the tracking error; see README).
        estimator, describe_options: signature estimator and its options (``max_gap``...).
        gaps: ``longest`` (default: describe the longest segment between gaps longer than
            ``max_gap``) or ``fill`` (a longer gap is an error); see :func:`describe_stage`.
        variants: reproduction variants, name → keyword arguments of
            :func:`reproduce.reproduce.reproduce`; the first one is written to ``rep.csv``,
            the others to ``rep_<name>.csv``.
        track_options: keyword options of the stereo tracker.
        rerun: write the Rerun recording.
        image_scale, jpeg_quality: camera images in the recording (resize factor, JPEG quality).
        max_frames: track at most this many frame pairs (None = all).
        frenet_max: most Frenet frames drawn along the path; dtw_lines: most DTW warping lines.
    """

    smoothing: str = "wavelet"
    smoothing_options: Mapping[str, Any] | None = None
    estimator: str = "polyfit"
    describe_options: Mapping[str, Any] = field(default_factory=dict)
    gaps: str = "longest"
    variants: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: {"faithful": {}})
    track_options: Mapping[str, Any] = field(default_factory=dict)
    rerun: bool = True
    image_scale: float = 0.5
    jpeg_quality: int = 80
    max_frames: int | None = None
    frenet_max: int = 40
    dtw_lines: int = 60

    def __post_init__(self) -> None:
        if self.smoothing not in SMOOTHING_METHODS:
            raise InputError(f"smoothing must be one of {', '.join(SMOOTHING_METHODS)}, "
                             f"got {self.smoothing!r}")
        if not self.variants:
            raise InputError("at least one reproduction variant is needed")
        if self.gaps not in GAP_POLICIES:
            raise InputError(f"gap policy must be one of {', '.join(GAP_POLICIES)}, got {self.gaps!r}")
        for name in self.variants:
            if not name or not all(c.isalnum() or c in "-_" for c in name):
                raise InputError(f"variant name {name!r} must be letters, digits, '-' or '_'")
        if self.max_frames is not None and self.max_frames < 1:
            raise InputError(f"max_frames must be positive, got {self.max_frames}")
        if not 0 < self.image_scale <= 1:
            raise InputError(f"image_scale must be in (0, 1], got {self.image_scale}")

    @property
    def primary(self) -> str:
        """Name of the primary variant (written to rep.csv)."""
        return next(iter(self.variants))

    @property
    def smoother_options(self) -> dict[str, Any]:
        """The smoother's options (given, or the defaults for the method)."""
        if self.smoothing_options is None:
            return dict(SMOOTHING_DEFAULTS[self.smoothing])
        return dict(self.smoothing_options)


@dataclass(frozen=True, eq=False)
class VariantResult:
    """One reproduction and how it compares with the described trajectory.

    Attributes:
        trajectory: the reproduction; frames: (M, 3, 3) its moving frames [T N B] (or None).
        signature: the reproduction re-described with the pipeline's estimator (or None).
        figures: JSON-ready numbers (ū, positional errors, ...).
        dtw_path: (L, 2) signature-sample pairs (original, reproduction) of the DTW match.
    """

    trajectory: Trajectory
    frames: np.ndarray | None
    signature: Signature | None
    figures: Mapping[str, Any]
    dtw_path: np.ndarray | None


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """Everything a run produced (``files`` are the final paths, after the rename)."""

    out_dir: Path
    files: Mapping[str, Path]
    report: Mapping[str, Any]
    trajectory: Trajectory
    smoothed: Trajectory
    signature: Signature
    variants: Mapping[str, VariantResult]


# --------------------------------------------------------------------------------------------
# Output directory safety
# --------------------------------------------------------------------------------------------

def check_output_dir(out: str | os.PathLike[str], inputs: Sequence[str | os.PathLike[str]] = (),
                     force: bool = False) -> Path:
    """Validate ``out`` as a run's output directory; returns it as a Path.

    Refuses a file, a non-empty directory without ``force``, and a directory that contains (or
    is) one of the ``inputs`` — replacing it would delete the input.
    """
    out_p = Path(out)
    if out_p.exists() and not out_p.is_dir():
        raise InputError(f"output {out_p} exists and is not a directory")
    res = out_p.resolve()
    for p in inputs:
        if p is None:
            continue
        q = Path(p).resolve()
        if q == res or res in q.parents:
            raise InputError(f"input {p} lies inside the output directory {out_p}; choose another --out")
    if out_p.is_dir() and any(out_p.iterdir()) and not force:
        raise InputError(f"output directory {out_p} is not empty; pass --force to replace it")
    return out_p


@contextlib.contextmanager
def staged_output_dir(out: str | os.PathLike[str], force: bool = False,
                      inputs: Sequence[str | os.PathLike[str]] = ()) -> Iterator[Path]:
    """Yield a hidden temporary sibling of ``out``; on success it replaces ``out`` in one rename.

    On error the temporary directory is removed and ``out`` is left as it was.
    """
    out_p = check_output_dir(out, inputs, force)
    for stale in remove_stale_partials(out_p):  # left by a run killed with SIGKILL
        print(f"trajsig: removed {stale}, the unfinished output of an earlier killed run", file=sys.stderr)
    tmp = make_staging_dir(out_p)  # .NAME.PID.XXXX.partial, mode 0777 & ~umask
    try:
        yield tmp
        check_output_dir(out_p, inputs, force)  # still safe after the (long) run?
        commit_staging_dir(tmp, out_p, replace=force)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------

def _finite(x: Any) -> Any:
    """JSON-safe: NaN/inf → None, numpy scalars → Python."""
    if isinstance(x, Mapping):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


def error_stats(values: np.ndarray) -> dict[str, float | int | None]:
    """Median, mean, RMS, 95th percentile and max of the finite values (None when there are none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "median": None, "mean": None, "rms": None, "p95": None, "max": None}
    return {"n": int(v.size), "median": float(np.median(v)), "mean": float(v.mean()),
            "rms": float(np.sqrt(np.mean(v**2))), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def tracking_figures(traj: Trajectory, n_frames: int | None = None) -> dict[str, Any]:
    """Frames tracked and the per-sample reprojection / epipolar error statistics (px)."""
    n = len(traj) if n_frames is None else int(n_frames)
    tracked = traj.n_valid
    valid = traj.valid
    lost_runs = np.diff(np.concatenate([[0], (~valid).astype(np.int8), [0]]))
    out: dict[str, Any] = {
        "frames_total": n, "frames_tracked": tracked, "frames_lost": n - tracked,
        "tracked_fraction": tracked / n if n else None,
        "lost_runs": int(np.count_nonzero(lost_runs == 1)),
    }
    for col in ("reproj_err_px", "epipolar_err_px"):
        if col in traj.columns:
            out[col] = error_stats(np.where(valid, traj.columns[col], np.nan))
    return out


def rig_figures(rig: StereoRig) -> dict[str, Any]:
    """Baseline, calibration RMS and image size of the rig."""
    return {"baseline": rig.baseline, "stereo_rms_px": rig.rms, "image_size": list(rig.left.image_size),
            "square_size": rig.square_size,
            "f_left_px": [rig.left.fx, rig.left.fy], "f_right_px": [rig.right.fx, rig.right.fy]}


def signature_figures(sig: Signature, smoothed: Trajectory) -> dict[str, Any]:
    """Sample counts and channel ranges of the signature."""
    d: dict[str, Any] = {"estimator": sig.estimator, "params": dict(sig.params), "samples": len(sig),
                         "lost_start": sig.lost_start, "lost_end": sig.lost_end, "units": sig.units,
                         "arc_length": smoothed.arc_length(), "has_speed": sig.speed is not None}
    for ch in ("kappa", "tau"):
        v = np.asarray(getattr(sig, ch))
        d[f"{ch}_median"] = float(np.nanmedian(v)) if np.any(np.isfinite(v)) else None
        d[f"{ch}_defined_fraction"] = float(np.mean(np.isfinite(v)))
    return d


# --------------------------------------------------------------------------------------------
# Stages
# --------------------------------------------------------------------------------------------

def smooth_stage(traj: Trajectory, method: str = "moving-average",
                 options: Mapping[str, Any] | None = None) -> Trajectory:
    """Smooth the tracked trajectory (lost samples stay lost)."""
    if method == "none":
        return traj
    from trajsig.signature.smoothing import SMOOTHERS

    if method not in SMOOTHERS:
        raise InputError(f"unknown smoother {method!r} (choose from {', '.join(SMOOTHERS)}, none)")
    return SMOOTHERS[method](traj, **dict(options or {}))


def describe_stage(traj: Trajectory, estimator: str = "polyfit",
                   options: Mapping[str, Any] | None = None, gaps: str = "fill",
                   pose: str = "fitted") -> Signature:
    """The generalized signature S = [κ, κ_s, τ, τ_s] (+ speed) of ``traj``.

    ``gaps``: ``fill`` bridges runs of up to ``options['max_gap']`` lost samples (default 3) and
    fails on a longer gap; ``longest`` does the same but, when longer gaps split the trajectory,
    describes the longest segment between them (``params['source_start']``/``source_stop``).
    ``pose``: ``fitted`` (default) stores the pose whose reproduction retraces the described
    positions (:func:`reproduce.pose.with_fitted_pose`), so the faithful variant gives back the
    original; ``frenet`` keeps the estimator's Frenet pose (cheaper, e.g. when only the
    channels are compared).
    """
    from trajsig.reproduce.pose import with_fitted_pose
    from trajsig.signature.estimation.describe import describe, describe_segments

    if gaps not in GAP_POLICIES:
        raise InputError(f"gap policy must be one of {', '.join(GAP_POLICIES)}, got {gaps!r}")
    if pose not in POSES:
        raise InputError(f"pose must be one of {', '.join(POSES)}, got {pose!r}")
    opts = dict(options or {})
    if gaps == "fill":
        sig = describe(traj, estimator=estimator, **opts)
    else:
        sig = max(describe_segments(traj, estimator, **opts), key=len)
    return with_fitted_pose(sig) if pose == "fitted" else sig


def reproduce_stage(sig: Signature, variants: Mapping[str, Mapping[str, Any]]
                    ) -> dict[str, tuple[Trajectory, np.ndarray | None] | str]:
    """Each variant's reproduction and its moving frames (M, 3, 3) (None if resampled), or the
    error message of a variant that could not be reproduced (the first, primary one raises)."""
    from trajsig.reproduce.reproduce import reproduce_full

    out: dict[str, tuple[Trajectory, np.ndarray | None] | str] = {}
    for i, (name, kwargs) in enumerate(variants.items()):
        try:
            r = reproduce_full(sig, **dict(kwargs))
        except ValueError as e:
            if i == 0:
                raise InputError(f"reproduction variant {name!r}: {e}") from None
            out[name] = " ".join(str(e).split())
            continue
        frames = r.frames if r.frames.shape[0] == len(r.trajectory) else None
        out[name] = (r.trajectory, frames)
    return out


def _pose_preserving(kwargs: Mapping[str, Any]) -> bool:
    """True when a variant should retrace the original point by point in time."""
    return (kwargs.get("start") is None and kwargs.get("frame") is None
            and float(kwargs.get("scale", 1.0) or 1.0) == 1.0 and not kwargs.get("reverse")
            and not kwargs.get("skip_first") and not kwargs.get("skip_last")
            and kwargs.get("speed_gain") in (None, 1.0) and kwargs.get("speed_profile") is None
            and kwargs.get("resample_step") in (None, 1.0))


def expected_signature(sig: Signature, kwargs: Mapping[str, Any]) -> Signature:
    """The signature a variant asks for: ``sig`` cut (skip), scaled (scale or constant speed
    gain, which scales the geometry) and reversed as :func:`reproduce.reproduce.reproduce` does."""
    from trajsig.reproduce.variants import reverse_signature, scale_signature, skip_signature

    out = skip_signature(sig, int(kwargs.get("skip_first") or 0), int(kwargs.get("skip_last") or 0))
    delta = float(kwargs.get("scale", 1.0) or 1.0) * float(kwargs.get("speed_gain") or 1.0)
    out = scale_signature(out, delta)
    return reverse_signature(out) if kwargs.get("reverse") else out


def compare_stage(reference: Trajectory, ref_sig: Signature, rep: Trajectory,
                  kwargs: Mapping[str, Any], estimator: str = "polyfit",
                  describe_options: Mapping[str, Any] | None = None
                  ) -> tuple[dict[str, Any], Signature | None, np.ndarray | None]:
    """Compare a reproduction with what its variant asked for.

    Returns the figures, the reproduction's re-described signature and the DTW path (L, 2):
    pairs (sample of the reference signature, sample of the reproduction's signature), so that
    a reversed or partial reproduction is matched with the right part of the original. Figures:

    - ``ubar``, ``u``, ``path_length``: DTW (the paper's Eq. 15) between the reproduction's
      re-described signature and the *expected* one (:func:`expected_signature`: the reference
      signature cut, scaled and reversed as the variant asks);
    - ``aligned_rms``/``aligned_max`` (L): the expected positions (the reference at the signature
      samples, cut and reversed likewise; interpolated at j·S for ``resample_step`` S) against
      the reproduction, sample by sample when the counts agree, else along the DTW path, after
      the best rigid motion (similarity when the variant scales; ``align_scale`` = fitted
      reference/reproduction size ratio);
    - ``rms``/``max``/``end`` (L): plain distances at equal times, without alignment, for a
      pose-preserving variant (faithful: it starts from the described pose).
    """
    from trajsig.signature.matching.alignment import align
    from trajsig.signature.matching.compare import compare_signatures

    figs: dict[str, Any] = {"samples": len(rep), "arc_length": rep.arc_length()}
    try:
        rep_sig = describe_stage(rep, estimator, describe_options, pose="frenet")  # channels only
    except ValueError as e:
        figs["error"] = f"could not describe the reproduction: {' '.join(str(e).split())}"
        return figs, None, None
    want = expected_signature(ref_sig, kwargs)
    cmp = compare_signatures(want, rep_sig)
    figs.update(u=cmp.u, ubar=cmp.ubar, path_length=cmp.path_length)
    # expected positions, in the order the reproduction should visit them
    first, last = int(kwargs.get("skip_first") or 0), int(kwargs.get("skip_last") or 0)
    exp_xyz = signature_positions(ref_sig, reference)[first: len(ref_sig) - last]
    if kwargs.get("reverse"):
        exp_xyz = exp_xyz[::-1]
    rep_xyz = np.asarray(rep.xyz)
    step = kwargs.get("resample_step")
    if step is not None and kwargs.get("speed_profile") is None and exp_xyz.shape[0] >= 2:
        # sample j of a resampled reproduction lies at fractional index j*S of the original
        u = np.minimum(np.arange(rep_xyz.shape[0]) * float(step), exp_xyz.shape[0] - 1)
        idx = np.arange(exp_xyz.shape[0])
        interp = np.column_stack([np.interp(u, idx, exp_xyz[:, j]) for j in range(3)])
        pa, pb, used = interp, rep_xyz, "resampled index"
    elif exp_xyz.shape[0] == rep_xyz.shape[0]:
        pa, pb, used = exp_xyz, rep_xyz, "index"
    else:
        rep_xyz = signature_positions(rep_sig, rep)
        path = cmp.path if cmp.path is not None else np.zeros((0, 2), np.int64)
        pa, pb, used = exp_xyz[path[:, 0]], rep_xyz[path[:, 1]], "dtw"
    ok = np.all(np.isfinite(pa), axis=1) & np.all(np.isfinite(pb), axis=1)
    scaled = float(kwargs.get("scale", 1.0) or 1.0) != 1.0 or kwargs.get("speed_gain") not in (None, 1.0) \
        or kwargs.get("speed_profile") is not None
    if np.count_nonzero(ok) >= 3:
        al = align(pa[ok], pb[ok], scale=scaled)
        figs.update(aligned_rms=al.rms, aligned_max=al.max, align_scale=al.scale, correspondence=used,
                    pairs=int(al.n_pairs))
    if _pose_preserving(kwargs):
        ia, ib = _equal_times(reference.t, rep.t)
        d = np.linalg.norm(reference.xyz[ia] - rep.xyz[ib], axis=1)
        d = d[np.isfinite(d)]
        if d.size:
            figs.update(rms=float(np.sqrt(np.mean(d**2))), max=float(d.max()), end=float(d[-1]))
    path = None
    if cmp.path is not None:  # expected-signature samples -> samples of the reference signature
        orig = np.arange(first, len(ref_sig) - last)
        if kwargs.get("reverse"):
            orig = orig[::-1]
        path = np.column_stack([orig[cmp.path[:, 0]], cmp.path[:, 1]])
    return figs, rep_sig, path


def _equal_times(ta: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (into ta, tb) of equal times (to 1e-6 of a sample interval)."""
    if len(ta) == 0 or len(tb) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    dt = np.diff(ta)
    tol = 1e-6 * (float(np.median(dt)) if dt.size else 1.0)
    k = np.clip(np.searchsorted(ta, tb), 0, len(ta) - 1)
    k0 = np.clip(k - 1, 0, len(ta) - 1)
    k = np.where(np.abs(ta[k0] - tb) < np.abs(ta[k] - tb), k0, k)
    ok = np.abs(ta[k] - tb) <= tol
    return k[ok], np.flatnonzero(ok)


def signature_positions(sig: Signature, traj: Trajectory) -> np.ndarray:
    """(M, 3) positions of ``traj`` at the signature's sample times (nearest row)."""
    k = np.clip(np.searchsorted(traj.t, sig.t), 0, len(traj) - 1)
    k0 = np.clip(k - 1, 0, len(traj) - 1)
    pick = np.where(np.abs(traj.t[k0] - sig.t) < np.abs(traj.t[k] - sig.t), k0, k)
    return np.asarray(traj.xyz)[pick]


# --------------------------------------------------------------------------------------------
# Post-tracking chain (also usable on a trajectory file)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Processed:
    """Results of the post-tracking stages and their timings (s)."""

    smoothed: Trajectory
    signature: Signature
    variants: Mapping[str, VariantResult]
    timings: Mapping[str, float]
    failed: Mapping[str, str] = field(default_factory=dict)


def process_trajectory(traj: Trajectory, config: PipelineConfig,
                       progress: Callable[[str], None] | None = None) -> Processed:
    """smooth → describe → reproduce → compare on an already tracked trajectory."""
    say = progress or (lambda _msg: None)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    say(f"smoothing ({config.smoothing})")
    smoothed = smooth_stage(traj, config.smoothing, config.smoother_options)
    timings["smooth"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say(f"describing ({config.estimator})")
    sig = describe_stage(smoothed, config.estimator, config.describe_options, config.gaps)
    timings["describe"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say(f"reproducing {len(config.variants)} variant(s)")
    reps = reproduce_stage(sig, config.variants)
    timings["reproduce"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say("comparing")
    results: dict[str, VariantResult] = {}
    failed: dict[str, str] = {}
    for name, item in reps.items():
        if isinstance(item, str):
            say(f"variant {name} could not be reproduced: {item}")
            failed[name] = item
            continue
        rep, frames = item
        figs, rep_sig, path = compare_stage(smoothed, sig, rep, config.variants[name], config.estimator,
                                            config.describe_options)
        figs = {"parameters": _variant_parameters(config.variants[name]), **figs}
        results[name] = VariantResult(rep, frames, rep_sig, figs, path)
    timings["compare"] = time.perf_counter() - t0
    return Processed(smoothed, sig, results, timings, failed)


def _variant_parameters(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The variant's non-default reproduce() arguments, JSON-ready."""
    import inspect

    from trajsig.reproduce.reproduce import reproduce_full

    defaults = {k: p.default for k, p in inspect.signature(reproduce_full).parameters.items()
                if p.default is not inspect.Parameter.empty}
    out: dict[str, Any] = {}
    for k, v in kwargs.items():
        d = defaults.get(k, inspect.Parameter.empty)
        if v is None or (d is not inspect.Parameter.empty and not isinstance(v, np.ndarray | list | tuple)
                         and v == d):
            continue
        if k == "speed_profile":
            out[k] = f"{len(v[0])} knots"
        else:
            out[k] = _finite(np.asarray(v).tolist() if isinstance(v, np.ndarray | list | tuple) else v)
    return out


# --------------------------------------------------------------------------------------------
# Rerun
# --------------------------------------------------------------------------------------------

def log_results(logger: Any, traj: Trajectory, processed: Processed, config: PipelineConfig) -> None:
    """Trajectories, variants, signature series, Frenet frames and DTW lines into ``logger``."""
    from trajsig import rerun_log as rl

    smoothed, sig = processed.smoothed, processed.signature
    logger.log_growing_trajectory("world/trajectory/tracked", traj, rl.TRACKED_COLOR, head=True)
    sm = smoothed if "frame" in smoothed.columns or "frame" not in traj.columns else \
        smoothed.with_columns(frame=traj.columns["frame"])
    logger.log_growing_trajectory("world/trajectory/smoothed", sm, rl.SMOOTHED_COLOR)
    logger.log_reproductions({n: v.trajectory for n, v in processed.variants.items()})
    ref_frames = traj.columns.get("frame")
    sig_frames = rl.frames_for_times(sig.t, traj.t, ref_frames, rl._rate_of(traj.t))
    logger.log_signature(sig, "tracked", frames=sig_frames, color=rl.SMOOTHED_COLOR)
    primary = processed.variants[config.primary]
    rep_tr = primary.trajectory
    if primary.frames is not None:
        fr = rl.frames_for_times(rep_tr.t, traj.t, ref_frames, rl._rate_of(traj.t))
        logger.log_frenet(rep_tr.with_columns(frame=fr), frames=primary.frames, max_frames=config.frenet_max)
    else:
        logger.log_frenet(sm, max_frames=config.frenet_max)
    sig_xyz = signature_positions(sig, smoothed)
    for i, (name, v) in enumerate(processed.variants.items()):
        if v.signature is not None:
            f = rl.frames_for_times(v.signature.t, traj.t, ref_frames, rl._rate_of(traj.t))
            logger.log_signature(v.signature, name, frames=f, color=rl.variant_color(i))
        if v.dtw_path is not None and v.signature is not None:
            rep_xyz = signature_positions(v.signature, v.trajectory)
            logger.log_dtw(name, sig_xyz, rep_xyz, v.dtw_path, max_lines=config.dtw_lines,
                           color=rl.variant_color(i))
    logger.log_error_series(traj)
    logger.send_blueprint(rl.blueprint_for(sig, traj, list(processed.variants)))


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------

def write_report(report: Mapping[str, Any], path: str | os.PathLike[str]) -> None:
    """report.json (NaN → null), atomically."""
    from trajsig.signature.atomic import atomic_write_text

    atomic_write_text(path, json.dumps(_finite(report), indent=2, sort_keys=False) + "\n")


def write_outputs(out: Path, traj: Trajectory, processed: Processed, config: PipelineConfig
                  ) -> dict[str, Path]:
    """traj.csv, smooth.csv, sig.npz, rep.csv, rep_<variant>.csv into ``out``."""
    files = {"trajectory": out / "traj.csv", "smoothed": out / "smooth.csv", "signature": out / "sig.npz"}
    save_trajectory(traj, files["trajectory"])
    save_trajectory(processed.smoothed, files["smoothed"])
    save_signature(processed.signature, files["signature"])
    for name, v in processed.variants.items():
        key = "reproduction" if name == config.primary else f"reproduction_{name}"
        files[key] = out / ("rep.csv" if name == config.primary else f"rep_{name}.csv")
        save_trajectory(v.trajectory, files[key])
    return files


def _relative_to(paths: Mapping[str, Any], out: Path) -> dict[str, Any]:
    """Paths inside ``out`` relative to it (the staging directory is renamed afterwards)."""
    res: dict[str, Any] = {}
    root = out.resolve()
    for k, v in paths.items():
        if isinstance(v, str | os.PathLike):
            p = Path(v).resolve()
            res[k] = str(p.relative_to(root)) if root in p.parents else str(v)
        else:
            res[k] = v
    return res


def _jsonable(v: Any) -> Any:
    """Dataclasses as dicts, tuples as lists, anything else not JSON-native as its repr."""
    import dataclasses

    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _jsonable(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, str | int | float | bool) or v is None:
        return v
    return repr(v)


def base_report(inputs: Mapping[str, Any], config: PipelineConfig) -> dict[str, Any]:
    """The report's header: schema, version, time, inputs and settings."""
    return {
        "schema": REPORT_SCHEMA,
        "trajsig_version": __version__,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "host": {"python": platform.python_version(), "machine": platform.machine(),
                 "cpus": os.cpu_count()},
        "inputs": {k: str(v) for k, v in inputs.items() if v is not None},
        "settings": {"smoothing": config.smoothing, "smoothing_options": config.smoother_options,
                     "estimator": config.estimator, "describe_options": dict(config.describe_options),
                     "gaps": config.gaps,
                     "primary_variant": config.primary,
                     "track_options": {k: _jsonable(v) for k, v in config.track_options.items()}},
    }


# --------------------------------------------------------------------------------------------
# Tracking (with the camera images streamed into the recording as they pass)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Tracked:
    """The tracking stage's output: the 3-D trajectory and bookkeeping."""

    trajectory: Trajectory
    n_frames: int
    n_unreadable: int
    init_frame: int
    init_rois: tuple[tuple[int, int, int, int], tuple[int, int, int, int]]
    seconds: float


def open_stereo(left: str | os.PathLike[str], right: str | os.PathLike[str], sync: str = "strict",
                fps: float | None = None, max_frames: int | None = None) -> Any:
    """A :class:`capture.sources.StereoSource` for two SRC arguments (video, folder or glob)."""
    from trajsig.capture.sources import StereoSource, open_source

    src = StereoSource(open_source(left, fps), open_source(right, fps), sync=sync)
    return src if max_frames is None else _Limited(src, max_frames)


class _Limited:
    """The first ``n`` pairs of a stereo source (same attributes)."""

    def __init__(self, src: Any, n: int) -> None:
        self._src, self._n = src, int(n)
        self.left, self.right, self.sync = src.left, src.right, src.sync

    @property
    def n_frames(self) -> int:
        n = self._src.n_frames
        return self._n if n is None else min(n, self._n)

    @property
    def fps(self) -> float:
        return self._src.fps

    def __iter__(self) -> Iterator[Any]:
        for k, fr in enumerate(self._src):
            if k >= self._n:
                return
            yield fr


def track_stage(source: Any, rig: StereoRig, options: Mapping[str, Any] | None = None,
                logger: Any = None, progress: Callable[[int], None] | None = None) -> Tracked:
    """Track the hand in both views and triangulate (capture.stereo_tracking.track_stereo).

    ``options``: ``config`` (StereoTrackingConfig), ``roi_left``, ``roi_right``. With a
    ``logger`` every frame pair is logged as it is tracked (images + window + centre), so the
    video is decoded once and never buffered.
    """
    from trajsig.capture.stereo_tracking import track_stereo

    opts = dict(options or {})
    on_frame = None
    if logger is not None:
        def on_frame(fr: Any, ol: Any, orr: Any, status: int) -> None:
            logger.log_frame(int(fr.index), float(fr.t), {"left": fr.left, "right": fr.right},
                             overlays={"left": (ol.centre, ol.window), "right": (orr.centre, orr.window)})
    t0 = time.perf_counter()
    res = track_stereo(source, rig, config=opts.get("config"), roi_left=opts.get("roi_left"),
                       roi_right=opts.get("roi_right"), progress=progress, on_frame=on_frame)
    return Tracked(res.trajectory, res.n_frames, res.n_unreadable, res.init_frame, res.init_rois,
                   time.perf_counter() - t0)


# --------------------------------------------------------------------------------------------
# The whole run
# --------------------------------------------------------------------------------------------

def run_into(out: Path, left: str | os.PathLike[str], right: str | os.PathLike[str], rig: StereoRig,
             config: PipelineConfig, *, rrd: Path | None = None, sync: str = "strict",
             fps: float | None = None, inputs: Mapping[str, Any] | None = None,
             extra_report: Callable[[Tracked, Processed], Mapping[str, Any]] | None = None,
             progress: bool = False, say: Callable[[str], None] | None = None,
             rrd_final: Path | None = None) -> PipelineResult:
    """Run every stage, writing into the existing directory ``out`` (no staging; see
    :func:`run_pipeline`). ``rrd`` defaults to ``out/run.rrd`` (``rrd_final``: where it will be
    once renamed, for the report); ``extra_report`` adds sections to report.json (the demo's
    ground truth)."""
    from trajsig import rerun_log as rl

    say = say or (lambda _m: None)
    t_start = time.perf_counter()
    source = open_stereo(left, right, sync=sync, fps=fps, max_frames=config.max_frames)
    rrd_path = (out / "run.rrd") if rrd is None else rrd
    logger = None
    if config.rerun:
        logger = rl.RunLogger(rrd_path, image_scale=config.image_scale, jpeg_quality=config.jpeg_quality,
                              recording_name=f"trajsig run {Path(left).name} / {Path(right).name}")
        logger.log_rig(rig)
    bar = None
    try:
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=source.n_frames, unit="pair", desc="tracking", leave=False, dynamic_ncols=True)
        say(f"tracking {source.n_frames or '?'} stereo pairs")
        tracked = track_stage(source, rig, config.track_options, logger=logger,
                              progress=None if bar is None else bar.update)
        if bar is not None:
            bar.close()
            bar = None
        traj = tracked.trajectory
        say(f"tracked {traj.n_valid} of {len(traj)} frames in {tracked.seconds:.1f} s")
        processed = process_trajectory(traj, config, progress=say)
        files = write_outputs(out, traj, processed, config)
        timings = {"track": tracked.seconds, **processed.timings}
        report = base_report(_relative_to({"left": left, "right": right, **(inputs or {})}, out), config)
        report["rig"] = rig_figures(rig)
        report["tracking"] = {**tracking_figures(traj, tracked.n_frames), "init_frame": tracked.init_frame,
                              "init_rois": {"left": list(tracked.init_rois[0]),
                                            "right": list(tracked.init_rois[1])},
                              "frames_unreadable": tracked.n_unreadable,
                              "pairs_per_second": tracked.n_frames / max(tracked.seconds, 1e-9)}
        report["signature"] = signature_figures(processed.signature, processed.smoothed)
        report["reproduction"] = {n: dict(v.figures) for n, v in processed.variants.items()}
        for n, msg in processed.failed.items():
            report["reproduction"][n] = {"parameters": _variant_parameters(config.variants[n]), "error": msg}
        if extra_report is not None:
            report.update(extra_report(tracked, processed))
        if logger is not None:
            t0 = time.perf_counter()
            say("logging results to Rerun")
            log_results(logger, traj, processed, config)
            timings["rerun_results"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_start
        report["timings_s"] = timings
        names = {k: v.name for k, v in files.items()}
        names["report"] = "report.json"
        if logger is not None:
            shown = rrd_final or rrd_path
            names["recording"] = shown.name if shown.parent == out else str(shown)
        report["outputs"] = names
        if logger is not None:
            logger.log_report(_finite(report))
            logger.close()
            logger = None
        write_report(report, out / "report.json")
        files["report"] = out / "report.json"
        if config.rerun:
            files["recording"] = rrd_path
        return PipelineResult(out, files, report, traj, processed.smoothed, processed.signature,
                              processed.variants)
    finally:
        if bar is not None:
            bar.close()
        if logger is not None:
            logger.close()


def run_pipeline(left: str | os.PathLike[str], right: str | os.PathLike[str], rig: StereoRig,
                 out: str | os.PathLike[str], config: PipelineConfig | None = None, *,
                 force: bool = False, rrd: str | os.PathLike[str] | None = None, sync: str = "strict",
                 fps: float | None = None, inputs: Mapping[str, Any] | None = None,
                 progress: bool = False, say: Callable[[str], None] | None = None) -> PipelineResult:
    """track → smooth → describe → reproduce → compare for a stereo recording.

    Writes traj.csv, smooth.csv, sig.npz, rep.csv (+ rep_<variant>.csv), report.json and the
    Rerun recording (``out/run.rrd``, or ``rrd``) into ``out``, which appears only when
    complete. Refuses a non-empty ``out`` unless ``force``.
    """
    cfg = config or PipelineConfig()
    out_p = Path(out)
    src_inputs = [p for p in (left, right, *(inputs or {}).values()) if isinstance(p, str | os.PathLike)]
    rrd_p = None if rrd is None else Path(rrd)
    inside = rrd_p is not None and (rrd_p.resolve().parent == out_p.resolve())
    if rrd_p is not None and not inside:
        if rrd_p.exists() and not force:
            raise InputError(f"recording {rrd_p} exists; pass --force to overwrite it")
        if rrd_p.is_dir():
            raise InputError(f"recording {rrd_p} is a directory")
    with staged_output_dir(out_p, force=force, inputs=src_inputs) as tmp:
        if rrd_p is None or inside:
            target = tmp / (rrd_p.name if rrd_p is not None else "run.rrd")
            res = run_into(tmp, left, right, rig, cfg, rrd=target, sync=sync, fps=fps, inputs=inputs,
                           progress=progress, say=say)
        else:
            from trajsig.signature.atomic import atomic_path

            with atomic_path(rrd_p) as tmp_rrd:
                res = run_into(tmp, left, right, rig, cfg, rrd=tmp_rrd, sync=sync, fps=fps, inputs=inputs,
                               progress=progress, say=say, rrd_final=rrd_p)
    files = {k: (out_p / p.relative_to(tmp)) if tmp in p.parents else p for k, p in res.files.items()}
    if rrd_p is not None and not inside and cfg.rerun:
        files["recording"] = rrd_p
    return PipelineResult(out_p, files, res.report, res.trajectory, res.smoothed, res.signature, res.variants)
