"""Report figures of the tracked trajectory, the rig and the signature (pure functions)."""

from __future__ import annotations

import numpy as np

from trajsig.calibration.rig import StereoRig
from trajsig.pipeline.json_types import JsonDict
from trajsig.signature.gaps import true_runs
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


def error_stats(values: np.ndarray) -> dict[str, float | int | None]:
    """Median, mean, RMS, 95th percentile and max of the finite values (None when there are none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "median": None, "mean": None, "rms": None, "p95": None, "max": None}
    return {"n": int(v.size), "median": float(np.median(v)), "mean": float(v.mean()),
            "rms": float(np.sqrt(np.mean(v**2))), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def tracking_figures(traj: Trajectory, n_frames: int | None = None) -> JsonDict:
    """Frames tracked and the per-sample reprojection / epipolar error statistics (px)."""
    n = len(traj) if n_frames is None else int(n_frames)
    tracked = traj.n_valid
    valid = traj.valid
    out: JsonDict = {
        "frames_total": n, "frames_tracked": tracked, "frames_lost": n - tracked,
        "tracked_fraction": tracked / n if n else None,
        "lost_runs": int(true_runs(~valid).shape[0]),
    }
    for col in ("reproj_err_px", "epipolar_err_px"):
        if col in traj.columns:
            out[col] = error_stats(np.where(valid, traj.columns[col], np.nan))
    return out


def rig_figures(rig: StereoRig) -> JsonDict:
    """Baseline, calibration RMS and image size of the rig."""
    return {"baseline": rig.baseline, "stereo_rms_px": rig.rms, "image_size": list(rig.left.image_size),
            "square_size": rig.square_size,
            "f_left_px": [rig.left.fx, rig.left.fy], "f_right_px": [rig.right.fx, rig.right.fy]}


#: Length unit reported for a tracked trajectory: the rig file names no unit (lengths are in the
#: calibration board's square units, e.g. metres or inches), so none is invented.
RIG_UNITS = "rig units"


def signature_figures(sig: Signature, smoothed: Trajectory) -> JsonDict:
    """Sample counts, length unit and channel ranges of the signature (a tracked trajectory's
    signature is in :data:`RIG_UNITS`, given by the pipeline)."""
    d: JsonDict = {"estimator": sig.estimator, "params": dict(sig.params), "samples": len(sig),
                   "lost_start": sig.lost_start, "lost_end": sig.lost_end, "units": sig.units,
                   "arc_length": smoothed.arc_length(), "has_speed": sig.speed is not None}
    for ch in ("kappa", "tau"):
        v = np.asarray(getattr(sig, ch))
        d[f"{ch}_median"] = float(np.nanmedian(v)) if np.any(np.isfinite(v)) else None
        d[f"{ch}_defined_fraction"] = float(np.mean(np.isfinite(v)))
    d["median_relative_se"] = median_relative_se(sig)
    return d


def median_relative_se(sig: Signature) -> JsonDict | None:
    """Per channel (κ, κ_s, τ, τ_s, speed) the median over samples of se / |value| (samples where
    both are finite and the value is non-zero; None if there are none), or None without
    standard errors."""
    if sig.kappa_se is None:
        return None
    out: JsonDict = {}
    for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed"):
        v, se = getattr(sig, ch), getattr(sig, ch + "_se")
        if v is None or se is None:
            out[ch] = None
            continue
        ok = np.isfinite(v) & np.isfinite(se) & (v != 0)
        out[ch] = float(np.median(se[ok] / np.abs(v[ok]))) if ok.any() else None
    return out
