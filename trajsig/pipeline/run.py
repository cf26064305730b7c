"""The whole run on a stereo recording: track → smooth → describe → reproduce → compare, with the
report and the Rerun recording; :func:`run_pipeline` stages the output directory,
:func:`run_into` writes into an existing one."""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from trajsig.calibration.rig import StereoRig
from trajsig.pipeline.config import PipelineConfig, PipelineResult, Processed, Tracked
from trajsig.pipeline.figures import RIG_UNITS
from trajsig.pipeline.json_types import JsonDict
from trajsig.pipeline.outputs import json_safe, staged_output_dir, write_outputs, write_report
from trajsig.pipeline.recording import log_results
from trajsig.pipeline.report import RunRecord, build_report, relative_to
from trajsig.pipeline.stages import process_trajectory
from trajsig.pipeline.tracking import LimitedSource, open_stereo, track_stage
from trajsig.signature.errors import InputError

if TYPE_CHECKING:
    from trajsig.capture.sources import StereoSource
    from trajsig.rerun_log import RunLogger

PathLike = str | os.PathLike[str]
ExtraReport = Callable[[Tracked, Processed], JsonDict]
"""Adds sections to report.json from the tracking and post-tracking results (the demo's truth)."""


@dataclass(frozen=True)
class RunInputs:
    """Where a run reads from.

    Attributes:
        left, right: the two recordings (video, image folder or glob).
        rig: the calibrated rig.
        sync: pairing policy of the streams; fps: frame rate of image folders / override.
        files: further input files for the report (name → path, e.g. the rig file).
    """

    left: PathLike
    right: PathLike
    rig: StereoRig
    sync: str = "strict"
    fps: float | None = None
    files: Mapping[str, PathLike] | None = None


def _open_logger(rrd_path: Path, inputs: RunInputs, config: PipelineConfig) -> RunLogger | None:
    if not config.rerun:
        return None
    from trajsig import rerun_log as rl

    logger = rl.RunLogger(rrd_path, image_scale=config.image_scale, jpeg_quality=config.jpeg_quality,
                          recording_name=f"trajsig run {Path(inputs.left).name} / {Path(inputs.right).name}")
    logger.log_rig(inputs.rig)
    return logger


@contextlib.contextmanager
def _progress_bar(total: int | None, show: bool) -> Iterator[Callable[[int], None] | None]:
    """The command's progress over the tracked pairs (:class:`trajsig.progress.Progress`)."""
    from trajsig.progress import Progress

    with Progress(total, "tracking", "pairs", enabled=show) as bar:
        yield bar.update


def _track(source: StereoSource | LimitedSource, inputs: RunInputs, config: PipelineConfig,
           logger: RunLogger | None, progress: bool, say: Callable[[str], None]) -> Tracked:
    say(f"tracking {source.n_frames or '?'} stereo pairs")
    with _progress_bar(source.n_frames, progress) as update:
        tracked = track_stage(source, inputs.rig, config.track, logger=logger, progress=update)
    traj = tracked.trajectory
    say(f"tracked {traj.n_valid} of {len(traj)} frames in {tracked.seconds:.1f} s")
    return tracked


def _output_names(files: Mapping[str, Path], out: Path, shown_rrd: Path | None) -> dict[str, str]:
    names = {k: v.name for k, v in files.items()}
    names["report"] = "report.json"
    if shown_rrd is not None:
        names["recording"] = shown_rrd.name if shown_rrd.parent == out else str(shown_rrd)
    return names


def run_into(out: Path, inputs: RunInputs, config: PipelineConfig, *, rrd: Path | None = None,
             rrd_final: Path | None = None, extra_report: ExtraReport | None = None,
             progress: bool = False, say: Callable[[str], None] | None = None) -> PipelineResult:
    """Run every stage, writing into the existing directory ``out`` (no staging; see
    :func:`run_pipeline`). ``rrd`` defaults to ``out/run.rrd`` (``rrd_final``: where it will be
    once renamed, for the report); ``extra_report`` adds sections to report.json."""
    say = say or (lambda _m: None)
    t_start = time.perf_counter()
    source = open_stereo(inputs.left, inputs.right, sync=inputs.sync, fps=inputs.fps,
                         max_frames=config.max_frames)
    rrd_path = (out / "run.rrd") if rrd is None else rrd
    logger = _open_logger(rrd_path, inputs, config)
    try:
        tracked = _track(source, inputs, config, logger, progress, say)
        traj = tracked.trajectory
        processed = process_trajectory(traj, config, progress=say, units=RIG_UNITS)
        files = write_outputs(out, traj, processed, config)
        timings = {"track": tracked.seconds, **processed.timings}
        extra = extra_report(tracked, processed) if extra_report is not None else {}
        if logger is not None:
            t0 = time.perf_counter()
            say("logging results to Rerun")
            log_results(logger, traj, processed, config)
            timings["rerun_results"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_start
        shown = (rrd_final or rrd_path) if logger is not None else None
        paths = {"left": inputs.left, "right": inputs.right, **(inputs.files or {})}
        record = RunRecord(relative_to(paths, out), inputs.rig, tracked, processed,
                           _output_names(files, out, shown), timings, extra)
        report = build_report(record, config)
        if logger is not None:
            logger.log_report(json_safe(report))
            logger.close()
            logger = None
        write_report(report, out / "report.json")
        files["report"] = out / "report.json"
        if config.rerun:
            files["recording"] = rrd_path
        return PipelineResult(out, files, report, traj, processed.smoothed, processed.signature,
                              processed.variants)
    finally:
        if logger is not None:
            logger.close()


def _check_rrd(rrd_p: Path | None, out_p: Path, force: bool) -> bool:
    """Validate a recording path outside the output directory; True if it is inside."""
    inside = rrd_p is not None and (rrd_p.resolve().parent == out_p.resolve())
    if rrd_p is not None and not inside:
        if rrd_p.exists() and not force:
            raise InputError(f"recording {rrd_p} exists; pass --force to overwrite it")
        if rrd_p.is_dir():
            raise InputError(f"recording {rrd_p} is a directory")
    return inside


def run_pipeline(inputs: RunInputs, out: PathLike, config: PipelineConfig | None = None, *,
                 force: bool = False, rrd: PathLike | None = None, progress: bool = False,
                 say: Callable[[str], None] | None = None) -> PipelineResult:
    """track → smooth → describe → reproduce → compare for a stereo recording.

    Writes traj.csv, smooth.csv, sig.npz, rep.csv (+ rep_<variant>.csv), report.json and the
    Rerun recording (``out/run.rrd``, or ``rrd``) into ``out``, which appears only when
    complete. Refuses a non-empty ``out`` unless ``force``.
    """
    cfg = config or PipelineConfig()
    out_p = Path(out)
    src_inputs = [p for p in (inputs.left, inputs.right, *(inputs.files or {}).values())
                  if isinstance(p, str | os.PathLike)]
    rrd_p = None if rrd is None else Path(rrd)
    inside = _check_rrd(rrd_p, out_p, force)
    with staged_output_dir(out_p, force=force, inputs=src_inputs) as tmp:
        if rrd_p is None or inside:
            target = tmp / (rrd_p.name if rrd_p is not None else "run.rrd")
            res = run_into(tmp, inputs, cfg, rrd=target, progress=progress, say=say)
        else:
            from trajsig.signature.atomic import atomic_path

            with atomic_path(rrd_p) as tmp_rrd:
                res = run_into(tmp, inputs, cfg, rrd=tmp_rrd, rrd_final=rrd_p, progress=progress, say=say)
    files = {k: (out_p / p.relative_to(tmp)) if tmp in p.parents else p for k, p in res.files.items()}
    if rrd_p is not None and not inside and cfg.rerun:
        files["recording"] = rrd_p
    return PipelineResult(out_p, files, res.report, res.trajectory, res.smoothed, res.signature, res.variants)
