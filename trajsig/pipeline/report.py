"""report.json: built by a pure function (:func:`build_report`) from what the run produced."""

from __future__ import annotations

import dataclasses
import os
import platform
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from trajsig import __version__
from trajsig.calibration.rig import StereoRig
from trajsig.pipeline.config import PipelineConfig, Processed, Tracked, TrackOptions
from trajsig.pipeline.figures import rig_figures, signature_figures, tracking_figures
from trajsig.pipeline.json_types import Json, JsonDict
from trajsig.signature.smoothing import step_options

REPORT_SCHEMA = "trajsig.report/1"


def relative_to(paths: Mapping[str, object], out: Path) -> dict[str, str]:
    """Paths inside ``out`` relative to it (the staging directory is renamed afterwards); other
    values as strings; None values dropped."""
    res: dict[str, str] = {}
    root = out.resolve()
    for k, v in paths.items():
        if v is None:
            continue
        if isinstance(v, str | os.PathLike):
            p = Path(v).resolve()
            res[k] = str(p.relative_to(root)) if root in p.parents else str(v)
        else:
            res[k] = str(v)
    return res


def _jsonable(v: object) -> Json:
    """Dataclasses as dicts, tuples as lists, anything else not JSON-native as its repr."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _jsonable(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, str | int | float | bool) or v is None:
        return v
    return repr(v)


def track_settings(track: TrackOptions) -> JsonDict:
    """The tracker options as report.json has them (only those given)."""
    out: JsonDict = {}
    if track.config is not None:
        out["config"] = _jsonable(track.config)
    if track.roi_left is not None and track.roi_right is not None:
        out["roi_left"] = _jsonable(tuple(track.roi_left))
        out["roi_right"] = _jsonable(tuple(track.roi_right))
    if track.target != "hand":
        out["target"] = track.target
    if track.ball_diameter is not None:
        out["ball_diameter"] = track.ball_diameter
    return out


def settings(config: PipelineConfig) -> JsonDict:
    """The report's ``settings`` section."""
    smooth = config.describe.smooth
    return {"smoothing": " + ".join(str(s.method) for s in smooth) or "none",
            "smoothing_options": step_options(smooth[0]) if len(smooth) == 1
            else [step_options(s) for s in smooth] if smooth else {},
            "estimator": str(config.describe.estimator),
            "describe_options": config.describe.to_json(),  # type: ignore[dict-item]
            "gaps": str(config.describe.gaps),
            "primary_variant": config.primary,
            "track_options": track_settings(config.track)}


def base_report(inputs: Mapping[str, object], config: PipelineConfig) -> JsonDict:
    """The report's header: schema, version, time, inputs and settings."""
    return {
        "schema": REPORT_SCHEMA,
        "trajsig_version": __version__,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "host": {"python": platform.python_version(), "machine": platform.machine(),
                 "cpus": os.cpu_count()},
        "inputs": {k: str(v) for k, v in inputs.items() if v is not None},
        "settings": settings(config),
    }


@dataclass(frozen=True, eq=False)
class RunRecord:
    """What one run produced, for its report: the pieces :func:`build_report` reads.

    Attributes:
        inputs: input name → path (relative to the output directory where inside it).
        rig, tracked, processed: the rig and the stages' outputs.
        outputs: output key → file name as shown in the report.
        timings: stage → seconds.
        extra: further report sections (the demo's ground truth).
    """

    inputs: Mapping[str, str]
    rig: StereoRig
    tracked: Tracked
    processed: Processed
    outputs: Mapping[str, str]
    timings: Mapping[str, float]
    extra: JsonDict = dataclasses.field(default_factory=dict)


def tracking_section(tracked: Tracked) -> JsonDict:
    """The report's ``tracking`` section."""
    return {**tracking_figures(tracked.trajectory, tracked.n_frames), "init_frame": tracked.init_frame,
            "init_rois": {"left": list(tracked.init_rois[0]), "right": list(tracked.init_rois[1])},
            "frames_unreadable": tracked.n_unreadable,
            **({"segmentation": tracked.segmentation, "segmentation_reason": tracked.segmentation_reason}
               if tracked.segmentation else {}),
            "pairs_per_second": tracked.n_frames / max(tracked.seconds, 1e-9)}


def reproduction_section(processed: Processed, config: PipelineConfig) -> JsonDict:
    """The report's ``reproduction`` section: figures per variant, or its error."""
    out: JsonDict = {n: dict(v.figures) for n, v in processed.variants.items()}
    for n, msg in processed.failed.items():
        out[n] = {"parameters": config.variants[n].parameters(), "error": msg}  # type: ignore[dict-item]
    return out


def build_report(record: RunRecord, config: PipelineConfig) -> JsonDict:
    """report.json as a dict (pure: the same record gives the same report, apart from the time)."""
    report = base_report(record.inputs, config)
    report["rig"] = rig_figures(record.rig)
    report["tracking"] = tracking_section(record.tracked)
    if config.track.ball_diameter is not None and record.tracked.trajectory.n_valid:
        from trajsig.capture.size_depth import size_depth, size_depth_summary

        sd = size_depth(record.tracked.trajectory, record.rig, config.track.ball_diameter)
        report["tracking"]["size_depth"] = size_depth_summary(sd)  # type: ignore[index]
    report["signature"] = signature_figures(record.processed.signature, record.processed.smoothed)
    report["reproduction"] = reproduction_section(record.processed, config)
    report.update(record.extra)
    report["timings_s"] = dict(record.timings)
    report["outputs"] = dict(record.outputs)
    return report
