"""What the pipeline does (:class:`PipelineConfig`) and what it hands from stage to stage."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from trajsig.reproduce.variant import Variant
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import DescribeOptions, GapPolicy, Pose
from trajsig.signature.signature_type import Signature
from trajsig.signature.smoothing import Wavelet
from trajsig.signature.trajectory import Trajectory

if TYPE_CHECKING:
    from trajsig.capture.ball import BallConfig
    from trajsig.capture.stereo_tracking import StereoTrackingConfig
    from trajsig.pipeline.json_types import JsonDict

DEFAULT_DESCRIBE = DescribeOptions(smooth=(Wavelet(levels=(1,)),), gaps=GapPolicy.LONGEST, pose=Pose.FITTED)
"""The pipeline's describe options: wavelet thresholding of the finest detail level only (light
on purpose: the polyfit estimator already fits over windows chosen from the noise level, and
heavier pre-smoothing flattens the curve — on the demo a span-7 moving average makes the 3-D
error 4× the tracking error; see README), the longest segment between long gaps, fitted pose."""


@dataclass(frozen=True)
class TrackOptions:
    """Options of the stereo tracker (:func:`capture.stereo_tracking.track_stereo`).

    Attributes:
        config: tracker parameters (None: the tracker's defaults).
        roi_left, roi_right: initial hand boxes (x, y, w, h) in px, both or neither (None: found
            automatically).
        target: ``"hand"`` (:func:`capture.stereo_tracking.track_stereo`) or ``"ball"``
            (:func:`capture.ball.track_ball`, with ``ball`` its parameters, None = defaults).
        ball_diameter: the ball's true diameter (rig length unit): report.json then compares the
            depth from its apparent size with the triangulated one (``tracking.size_depth``).
    """

    config: StereoTrackingConfig | None = None
    roi_left: tuple[float, float, float, float] | None = None
    roi_right: tuple[float, float, float, float] | None = None
    target: str = "hand"
    ball: BallConfig | None = None
    ball_diameter: float | None = None

    def __post_init__(self) -> None:
        if (self.roi_left is None) != (self.roi_right is None):
            raise InputError("give both initial hand boxes (left and right), or neither")
        if self.target not in ("hand", "ball"):
            raise InputError(f"tracking target must be hand or ball, got {self.target!r}")
        if self.target == "ball" and self.roi_left is not None:
            raise InputError("initial hand boxes are for the hand target; the ball is found automatically")
        if self.ball_diameter is not None and not (self.target == "ball" and self.ball_diameter > 0):
            raise InputError("a ball diameter needs the ball target and must be positive")


@dataclass(frozen=True)
class PipelineConfig:
    """What the pipeline does after tracking.

    Attributes:
        describe: the describe path (smoothing, estimator, gaps, pose; :data:`DEFAULT_DESCRIBE`).
            The gap policy is ``longest`` (describe the longest segment between gaps longer than
            ``max_gap``) or ``fill`` (a longer gap is an error).
        variants: reproduction variants, name → :class:`Variant`; the first one is written to
            ``rep.csv``, the others to ``rep_<name>.csv``.
        track: options of the stereo tracker.
        rerun: write the Rerun recording.
        image_scale, jpeg_quality: camera images in the recording (resize factor, JPEG quality).
        max_frames: track at most this many frame pairs (None = all).
        frenet_max: most Frenet frames drawn along the path; dtw_lines: most DTW warping lines.
    """

    describe: DescribeOptions = DEFAULT_DESCRIBE
    variants: Mapping[str, Variant] = field(default_factory=lambda: {"faithful": Variant()})
    track: TrackOptions = TrackOptions()
    rerun: bool = True
    image_scale: float = 0.5
    jpeg_quality: int = 80
    max_frames: int | None = None
    frenet_max: int = 40
    dtw_lines: int = 60

    def __post_init__(self) -> None:
        if not self.variants:
            raise InputError("at least one reproduction variant is needed")
        if self.describe.gaps not in (GapPolicy.FILL, GapPolicy.LONGEST):
            raise InputError(f"gap policy must be fill or longest, got {self.describe.gaps!r}")
        for name, v in self.variants.items():
            if not name or not all(c.isalnum() or c in "-_" for c in name):
                raise InputError(f"variant name {name!r} must be letters, digits, '-' or '_'")
            if not isinstance(v, Variant):
                raise InputError(f"variant {name!r} must be a Variant, got {type(v).__name__}")
        object.__setattr__(self, "variants", MappingProxyType(dict(self.variants)))
        if self.max_frames is not None and self.max_frames < 1:
            raise InputError(f"max_frames must be positive, got {self.max_frames}")
        if not 0 < self.image_scale <= 1:
            raise InputError(f"image_scale must be in (0, 1], got {self.image_scale}")

    @property
    def primary(self) -> str:
        """Name of the primary variant (written to rep.csv)."""
        return next(iter(self.variants))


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
    figures: JsonDict
    dtw_path: np.ndarray | None


@dataclass(frozen=True, eq=False)
class Processed:
    """Results of the post-tracking stages and their timings (s); ``failed``: variant name →
    why it could not be reproduced."""

    smoothed: Trajectory
    signature: Signature
    variants: Mapping[str, VariantResult]
    timings: Mapping[str, float]
    failed: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Tracked:
    """The tracking stage's output: the 3-D trajectory and bookkeeping."""

    trajectory: Trajectory
    n_frames: int
    n_unreadable: int
    init_frame: int
    init_rois: tuple[tuple[int, int, int, int], tuple[int, int, int, int]]
    seconds: float
    segmentation: str = ""
    segmentation_reason: str = ""


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """Everything a run produced (``files`` are the final paths, after the rename)."""

    out_dir: Path
    files: Mapping[str, Path]
    report: JsonDict
    trajectory: Trajectory
    smoothed: Trajectory
    signature: Signature
    variants: Mapping[str, VariantResult]
