"""The staged end-to-end pipeline: track → smooth → describe → reproduce → compare, with Rerun.

Each stage is a plain function of frozen inputs (:func:`track_stage`, :func:`smooth_stage`,
:func:`describe_stage`, :func:`reproduce_stage`, :func:`compare_stage`); :func:`run_pipeline`
chains them for a stereo recording, :func:`process_trajectory` for an already tracked trajectory.
Modules: ``config`` (what to do and what passes between stages), ``tracking``, ``stages``,
``assess`` (comparison of a reproduction with its variant), ``figures`` and ``report``
(report.json, built by a pure function), ``outputs`` (the staged output directory and its
files), ``recording`` (Rerun), ``run`` (the whole run).
"""

from trajsig.pipeline.assess import compare_stage, signature_positions
from trajsig.pipeline.config import (
    DEFAULT_DESCRIBE,
    PipelineConfig,
    PipelineResult,
    Processed,
    Tracked,
    TrackOptions,
    VariantResult,
)
from trajsig.pipeline.figures import error_stats, rig_figures, signature_figures, tracking_figures
from trajsig.pipeline.outputs import (
    check_output_dir,
    json_safe,
    staged_output_dir,
    write_outputs,
    write_report,
)
from trajsig.pipeline.report import REPORT_SCHEMA, RunRecord, base_report, build_report
from trajsig.pipeline.run import RunInputs, run_into, run_pipeline
from trajsig.pipeline.stages import describe_stage, process_trajectory, reproduce_stage, smooth_stage
from trajsig.pipeline.tracking import open_stereo, track_stage

__all__ = [
    "DEFAULT_DESCRIBE",
    "REPORT_SCHEMA",
    "PipelineConfig",
    "PipelineResult",
    "Processed",
    "RunInputs",
    "RunRecord",
    "TrackOptions",
    "Tracked",
    "VariantResult",
    "base_report",
    "build_report",
    "check_output_dir",
    "compare_stage",
    "describe_stage",
    "error_stats",
    "json_safe",
    "open_stereo",
    "process_trajectory",
    "reproduce_stage",
    "rig_figures",
    "run_into",
    "run_pipeline",
    "signature_figures",
    "signature_positions",
    "smooth_stage",
    "staged_output_dir",
    "track_stage",
    "tracking_figures",
    "write_outputs",
    "write_report",
]
