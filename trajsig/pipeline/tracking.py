"""The tracking stage: stereo sources and the tracker, with the camera images streamed into the
recording as they pass (the video is decoded once and never buffered)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from trajsig.calibration.rig import StereoRig
from trajsig.capture.sources import StereoFrame, StereoSource
from trajsig.pipeline.config import Tracked, TrackOptions

if TYPE_CHECKING:
    from trajsig.capture.tracker import Observation
    from trajsig.rerun_log import RunLogger


class LimitedSource:
    """The first ``n`` pairs of a stereo source (same attributes)."""

    def __init__(self, src: StereoSource, n: int) -> None:
        self._src, self._n = src, int(n)
        self.left, self.right, self.sync = src.left, src.right, src.sync

    @property
    def n_frames(self) -> int:
        n = self._src.n_frames
        return self._n if n is None else min(n, self._n)

    @property
    def fps(self) -> float:
        return self._src.fps

    def __iter__(self) -> Iterator[StereoFrame]:
        for k, fr in enumerate(self._src):
            if k >= self._n:
                return
            yield fr


def open_stereo(left: str | os.PathLike[str], right: str | os.PathLike[str], sync: str = "strict",
                fps: float | None = None, max_frames: int | None = None) -> StereoSource | LimitedSource:
    """A :class:`capture.sources.StereoSource` for two SRC arguments (video, folder or glob),
    limited to ``max_frames`` pairs when given."""
    from trajsig.capture.sources import open_source

    src = StereoSource(open_source(left, fps), open_source(right, fps), sync=sync)
    return src if max_frames is None else LimitedSource(src, max_frames)


def track_stage(source: StereoSource | LimitedSource, rig: StereoRig, options: TrackOptions | None = None,
                logger: RunLogger | None = None, progress: Callable[[int], None] | None = None) -> Tracked:
    """Track the hand in both views and triangulate (:func:`capture.stereo_tracking.track_stereo`;
    a thrown ball with ``options.target == "ball"``, :func:`capture.ball.track_ball`).

    With a ``logger`` every frame pair is logged as it is tracked (images + window + centre).
    """
    from trajsig.capture.stereo_tracking import track_stereo

    opts = options or TrackOptions()
    on_frame = None
    if logger is not None:
        def on_frame(fr: StereoFrame, ol: Observation, orr: Observation, status: int) -> None:
            logger.log_frame(int(fr.index), float(fr.t), {"left": fr.left, "right": fr.right},
                             overlays={"left": (ol.centre, ol.window), "right": (orr.centre, orr.window)})
    t0 = time.perf_counter()
    if opts.target == "ball":
        from trajsig.capture.ball import track_ball

        res = track_ball(source, rig, opts.ball, progress=progress, on_frame=on_frame)  # type: ignore[arg-type]
    else:
        res = track_stereo(source, rig, config=opts.config, roi_left=opts.roi_left,  # type: ignore[arg-type]
                           roi_right=opts.roi_right, progress=progress, on_frame=on_frame)
    return Tracked(res.trajectory, res.n_frames, res.n_unreadable, res.init_frame, res.init_rois,
                   time.perf_counter() - t0, getattr(res, "segmentation", ""),
                   getattr(res, "segmentation_reason", ""))
