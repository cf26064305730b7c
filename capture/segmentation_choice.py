"""``--segmentation auto``: pick the hand tracker that works on this recording.

Both trackers of :class:`capture.stereo_tracking.StereoTrackingSession` (colour-first CamShift and
the foreground-first palm tracker, :mod:`capture.fg_session`) are run on a prefix of the streams
(the first :data:`PREFIX_PAIRS` pairs, doubled while neither tracked a single pair and the stream
goes on). The one with more ``TRACKED`` pairs wins (a tie: the lower median epipolar error of its
tracked pairs; still tied, colour); then the whole recording is tracked with the winner from the
first frame (sources are re-read: video files and image folders re-open on each iteration). When
the prefix already covered the whole stream and nothing watches the frames, the winner's prefix
run is the result.

The choice and its reason are in :attr:`capture.stereo_tracking.TrackingResult.segmentation`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from trajsig.calibration.rig import StereoRig
from trajsig.capture.errors import CaptureError
from trajsig.capture.sources import StereoFrame, StereoSource
from trajsig.capture.status import TrackStatus

if TYPE_CHECKING:
    from trajsig.capture.stereo_tracking import StereoTrackingConfig, TrackingResult

#: Pairs of the first trial (doubled while neither tracker tracked anything).
PREFIX_PAIRS = 90
#: The trackers tried, in tie-break order after the epipolar error.
CANDIDATES = ("colour", "foreground")


@dataclass(frozen=True)
class TrialFigures:
    """One tracker on the prefix: ``tracked`` pairs of ``pairs``, median epipolar error (px, NaN
    without a tracked pair)."""

    segmentation: str
    pairs: int
    tracked: int
    median_epipolar_px: float


@dataclass(frozen=True)
class SegmentationChoice:
    """The chosen tracker, the figures of every trial and the reason in words."""

    chosen: str
    trials: tuple[TrialFigures, ...]
    reason: str


class PrefixSource:
    """The first ``n`` pairs of a :class:`StereoSource` (re-iterable as the source is)."""

    def __init__(self, source: StereoSource, n: int) -> None:
        self.source, self.n = source, n
        self.left, self.right = source.left, source.right
        self.fps = source.fps
        self.n_frames = n if source.n_frames is None else min(n, source.n_frames)

    def __iter__(self) -> Iterator[StereoFrame]:
        it = iter(self.source)
        try:
            yield from itertools.islice(it, self.n)
        finally:
            close = getattr(it, "close", None)
            if close is not None:
                close()


def _trial(source: PrefixSource, rig: StereoRig, config: StereoTrackingConfig, segmentation: str
           ) -> tuple[TrialFigures, TrackingResult | None]:
    """Run one tracker on the prefix; a run that found no hand counts 0 tracked pairs. Errors
    before the first pair was recorded (sizes, no frames) propagate."""
    from trajsig.capture.stereo_tracking import StereoTrackingSession, records_to_trajectory

    session = StereoTrackingSession(source, rig, dataclasses.replace(config, segmentation=segmentation))
    res = None
    try:
        res = session.run()
    except CaptureError:
        if not len(session.records):
            raise
    status = session.records.column("status")
    n_ok = int(np.sum(status == TrackStatus.TRACKED))
    epi = np.nan
    if n_ok:
        tj = res.trajectory if res is not None else records_to_trajectory(session.records, rig, refine=False)
        epi = float(np.nanmedian(np.asarray(tj.columns["epipolar_err_px"])[status == TrackStatus.TRACKED]))
    return TrialFigures(segmentation, len(session.records), n_ok, epi), res


def _rank(f: TrialFigures) -> tuple[float, float, int]:
    return (-f.tracked, f.median_epipolar_px if np.isfinite(f.median_epipolar_px) else np.inf,
            CANDIDATES.index(f.segmentation))


def _reason(best: TrialFigures, other: TrialFigures) -> str:
    why = ("more tracked pairs" if best.tracked != other.tracked else
           "same tracked pairs, lower median epipolar error"
           if best.median_epipolar_px != other.median_epipolar_px else "tie, colour preferred")
    return (f"auto: {best.segmentation} ({why}: {best.segmentation} tracked {best.tracked} of "
            f"{best.pairs} first pairs, median epipolar {best.median_epipolar_px:.2f} px; "
            f"{other.segmentation} {other.tracked}, {other.median_epipolar_px:.2f} px)")


def choose_segmentation(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig,
                        prefix: int = PREFIX_PAIRS
                        ) -> tuple[SegmentationChoice, TrackingResult | None, bool]:
    """Try both trackers on the first ``prefix`` pairs (doubling while neither tracks anything).

    Returns
    -------
    (choice, the winner's prefix result or None, whether the prefix covered the whole stream)
    """
    if prefix < 1:
        raise CaptureError("the segmentation trial needs at least one pair")
    n = prefix
    while True:
        pre = PrefixSource(source, n)
        runs = [_trial(pre, rig, config, s) for s in CANDIDATES]
        whole = all(f.pairs < n for f, _ in runs)
        if whole or any(f.tracked for f, _ in runs):
            break
        n *= 2
    ranked = sorted(runs, key=lambda r: _rank(r[0]))
    (best, best_res), (other, _) = ranked
    trials = tuple(f for f, _ in runs)
    return SegmentationChoice(best.segmentation, trials, _reason(best, other)), best_res, whole


def track_auto(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig,
               progress: Callable[[int], None] | None = None,
               on_frame: Callable[..., None] | None = None,
               on_choice: Callable[[str], None] | None = None) -> TrackingResult:
    """Choose the tracker (:func:`choose_segmentation`), then track the whole recording with it.

    ``on_choice`` is told the choice in words (:attr:`SegmentationChoice.reason`) before the full
    run (a message for the user, the debug video's title)."""
    from trajsig.capture.stereo_tracking import StereoTrackingSession

    choice, prefix_res, whole = choose_segmentation(source, rig, config)
    if on_choice is not None:
        on_choice(choice.reason)
    if whole and prefix_res is not None and on_frame is None:
        res = prefix_res
        if progress is not None:
            progress(res.n_frames)
    else:
        cfg = dataclasses.replace(config, segmentation=choice.chosen)
        res = StereoTrackingSession(source, rig, cfg, progress, on_frame).run()
    return dataclasses.replace(res, segmentation=choice.chosen, segmentation_reason=choice.reason)
