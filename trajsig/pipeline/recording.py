"""The pipeline's results in the Rerun recording (trajectories, variants, signature series,
Frenet frames, DTW lines, blueprint)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from trajsig.pipeline.assess import signature_positions
from trajsig.pipeline.config import PipelineConfig, Processed
from trajsig.signature.trajectory import Trajectory

if TYPE_CHECKING:
    from trajsig.rerun_log import RunLogger


def log_results(logger: RunLogger, traj: Trajectory, processed: Processed, config: PipelineConfig) -> None:
    """Trajectories, variants, signature series, Frenet frames and DTW lines into ``logger``."""
    from trajsig import rerun_log as rl

    smoothed, sig = processed.smoothed, processed.signature
    logger.log_growing_trajectory("world/trajectory/tracked", traj, rl.TRACKED_COLOR, head=True)
    sm = smoothed if "frame" in smoothed.columns or "frame" not in traj.columns else \
        smoothed.with_columns(frame=traj.columns["frame"])
    logger.log_growing_trajectory("world/trajectory/smoothed", sm, rl.SMOOTHED_COLOR)
    logger.log_reproductions({n: v.trajectory for n, v in processed.variants.items()})
    ref_frames = traj.columns.get("frame")
    rate = rl.rate_of(traj.t)
    sig_frames = rl.frames_for_times(sig.t, traj.t, ref_frames, rate)
    logger.log_signature(sig, "tracked", frames=sig_frames, color=rl.SMOOTHED_COLOR)
    primary = processed.variants[config.primary]
    rep_tr = primary.trajectory
    if primary.frames is not None:
        fr = rl.frames_for_times(rep_tr.t, traj.t, ref_frames, rate)
        logger.log_frenet(rep_tr.with_columns(frame=fr), frames=primary.frames, max_frames=config.frenet_max)
    else:
        logger.log_frenet(sm, max_frames=config.frenet_max)
    sig_xyz = signature_positions(sig, smoothed)
    for i, (name, v) in enumerate(processed.variants.items()):
        if v.signature is not None:
            f = rl.frames_for_times(v.signature.t, traj.t, ref_frames, rate)
            logger.log_signature(v.signature, name, frames=f, color=rl.variant_color(i))
        if v.dtw_path is not None and v.signature is not None:
            rep_xyz = signature_positions(v.signature, v.trajectory)
            logger.log_dtw(name, sig_xyz, rep_xyz, v.dtw_path, max_lines=config.dtw_lines,
                           color=rl.variant_color(i))
    logger.log_error_series(traj)
    logger.send_blueprint(rl.blueprint_for(sig, traj, list(processed.variants),
                                           cameras=getattr(logger, "camera_centres", ()),
                                           fps=round(rate, 3)))
