"""The default Rerun blueprint of a run and its 3-D eye placement."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import rerun.blueprint as rrb

from trajsig.rerun_log.entities import (
    CHANNEL_LABELS,
    PALETTE_NAMES,
    SIGNATURE_CHANNELS,
    VIEWS,
    camera_entity,
)
from trajsig.rerun_log.helpers import (
    robust_range,
)
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


def default_blueprint(variants: Sequence[str] = (), channels: Sequence[str] = SIGNATURE_CHANNELS, *,
                      ranges: Mapping[str, tuple[float, float] | None] | None = None,
                      eye: tuple[Sequence[float], Sequence[float]] | None = None,
                      with_cameras: bool = True, fps: float | None = None) -> rrb.Blueprint:
    """The saved layout, legible in a 1600×1000 window: on the left both camera views above the
    3-D view (tabs: trajectories, DTW warping of the primary variant); on the right the signature
    plots and the per-frame tracking errors in a two-column grid (another tab: the report).

    ``variants``: reproduction variant names, the first is the primary one (its re-described
    signature is plotted with the tracked one). ``ranges``: y range per channel (robust, so
    that a few huge values near stops do not flatten the plots). ``eye``: (position, target) of
    the 3-D camera in the world frame. ``fps``: playback rate of the ``frame`` timeline. The
    plots have no legend over the data: their titles say which colour is which.
    """
    primary = variants[0] if variants else None
    images = [camera_entity(v) + "/image/**" for v in VIEWS]
    eye_ctl = None
    if eye is not None:
        eye_ctl = rrb.EyeControls3D(position=list(eye[0]), look_target=list(eye[1]), eye_up=[0.0, -1.0, 0.0])
    view3d = rrb.Spatial3DView(
        origin="world", name="3-D trajectory (left-camera frame)",
        contents=["+ /world/**", *[f"- /{p}" for p in images], "- /world/dtw/**"],
        eye_controls=eye_ctl,
    )
    tabs3d: list[rrb.View] = [view3d]
    if primary is not None:
        tabs3d.append(rrb.Spatial3DView(origin="world", name=f"DTW warping ({primary})",
                                        contents=[f"+ /world/dtw/{primary}/**"], eye_controls=eye_ctl))
    legend = rrb.PlotLegend(visible=False)
    key = f" · orange tracked, {PALETTE_NAMES[0]} {primary}" if primary else ""
    plots = []
    for c in channels:
        rng = None if ranges is None else ranges.get(c)
        contents = [f"+ /signature/{c}/tracked"] + ([f"+ /signature/{c}/{primary}"] if primary else [])
        plots.append(rrb.TimeSeriesView(
            origin=f"signature/{c}", name=CHANNEL_LABELS.get(c, c) + key, contents=contents,
            plot_legend=legend,
            axis_y=None if rng is None else rrb.ScalarAxis(range=rng, zoom_lock=False)))
    errors = rrb.TimeSeriesView(origin="errors", plot_legend=legend,
                                name="error (px) · blue reproj., green epipolar")
    report = rrb.TextDocumentView(origin="report", name="report")
    # two columns of plots: each tall enough for several labelled y ticks
    right = rrb.Tabs(rrb.Grid(*plots, errors, grid_columns=2, name="signature and tracking errors"),
                     report, active_tab=0)
    if with_cameras:
        cams = [rrb.Spatial2DView(origin=camera_entity(v), name=f"{v} camera",
                                  contents=["$origin/**", "+ /world/trajectory/tracked"])
                for v in VIEWS]
        left: rrb.Container = rrb.Vertical(rrb.Horizontal(*cams), rrb.Tabs(*tabs3d, active_tab=0),
                                           row_shares=[2, 3])
    else:
        left = rrb.Tabs(*tabs3d, active_tab=0)
    root = rrb.Horizontal(left, right, column_shares=[11, 9])
    return rrb.Blueprint(root, rrb.TimePanel(timeline="frame", state="collapsed", fps=fps),
                         rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"),
                         collapse_panels=False)


HALF_FOV_DEG = 32.0
LABEL_PUSH = 1.6


def eye_for(traj: Trajectory,
            cameras: Sequence[Sequence[float]] = ()) -> tuple[list[float], list[float]] | None:
    """(position, target) of a 3-D eye that frames the trajectory and the cameras together.

    The eye looks at the path's centre from behind the cameras, above and to the left (world
    frame = left camera, x right, y down, z forward), as close as it can while both camera
    centres and the whole path stay in view. None without valid samples.
    """
    ok = traj.valid
    if not np.any(ok):
        return None
    pts = np.asarray(traj.xyz)[ok]
    c = pts.mean(axis=0)
    cams = np.asarray(cameras, dtype=np.float64).reshape(-1, 3)
    if cams.shape[0] == 0:
        cams = np.zeros((1, 3))
    direction = np.array([-0.25, -0.4, -1.0])  # behind the cameras, above and to the left
    direction /= np.linalg.norm(direction)
    # The closest eye on that line from the path's centre that has every camera centre and path
    # sample within HALF_FOV_DEG of its axis (the viewer's field of view is about 2 × 30°).
    target = c
    pts_all = np.vstack([pts, cams])
    span = max(float(np.linalg.norm(np.ptp(pts_all, axis=0))), 1e-3)
    position = target + 3.0 * span * direction
    for dist in np.linspace(0.3, 3.0, 55) * span:
        eye = target + dist * direction
        v = pts_all - eye
        cosang = (v @ -direction) / np.maximum(np.linalg.norm(v, axis=1), 1e-12)
        if np.all(cosang >= math.cos(math.radians(HALF_FOV_DEG))):
            position = eye
            break
    return position.tolist(), target.tolist()


def blueprint_for(sig: Signature, traj: Trajectory, variants: Sequence[str],
                  cameras: Sequence[Sequence[float]] = (), fps: float | None = None) -> rrb.Blueprint:
    """The default blueprint with plot ranges from ``sig`` and a 3-D eye framing ``traj`` and the
    ``cameras`` (their centres in the world frame, e.g. :attr:`RunLogger.camera_centres`)."""
    # Ranges from the interior samples: edge (shifted-window) and stop samples are the noisy ones.
    inner = np.ones(len(sig), dtype=bool)
    for flag in ("edge", "stop"):
        if flag in sig.flags:
            inner &= ~np.asarray(sig.flags[flag])
    if np.count_nonzero(inner) < 5:
        inner[:] = True
    ranges = {ch: robust_range(np.asarray(getattr(sig, ch))[inner]) for ch in SIGNATURE_CHANNELS
              if getattr(sig, ch) is not None}
    return default_blueprint(variants, ranges=ranges, eye=eye_for(traj, cameras), fps=fps)
