"""``--segmentation auto``: pick the hand tracker that works on this recording.

Both trackers of :class:`capture.stereo_tracking.StereoTrackingSession` (colour-first CamShift and
the foreground-first palm tracker, :mod:`capture.fg_session`) run side by side, each in its own
thread, over one reading of the streams (:mod:`capture.frame_feed`), on a prefix: the first
:data:`PREFIX_PAIRS` pairs, doubled while neither tracked a single pair and the stream goes on.
The one with more ``TRACKED`` pairs when the trial ends wins, a tie goes to colour (its centres
are the more precise:
:data:`capture.gating.COLOUR_CENTRE_FRACTION`; a lower epipolar error only says that the two views
agree, not that they are right); the trial ends early once one of them has tracked more pairs than
the other could reach by the end of the prefix (:func:`settled`: the same choice, sooner), or once
one of them has recorded :data:`CLEAR_AFTER` pairs without tracking a single one while the other
has tracked :data:`CLEAR_LEAD` (:func:`clearly_won`, a heuristic: a tracker that has found nothing
in a second of video is not worth running on beside one that tracks. Unlike :func:`settled` it can
change the winner: a tracker with 0 of 40 pairs could still reach 50 by pair 90 if it found the
hand late. On a long recording the trial is most of what `auto` costs over the tracker it chooses:
the colour tracker searching took 11.56 s CPU for 90 720x720 pairs against 8.43 s for the
foreground tracker, commit 96dc52b). The
loser is stopped and the winner's session simply goes on with the rest of the stream: no pair is
tracked twice and the streams are read once. The pairs a debug video or Rerun log should have seen
during the trial are handed to it after the choice (the trial keeps them).

The choice and its reason are in :attr:`capture.stereo_tracking.TrackingResult.segmentation`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from trajsig.calibration.rig import StereoRig
from trajsig.capture.errors import CaptureError
from trajsig.capture.frame_feed import FedRun, FedSource, FeedStopped, FrameFeed
from trajsig.capture.sources import StereoSource
from trajsig.capture.status import TrackStatus

if TYPE_CHECKING:
    from trajsig.capture.stereo_tracking import StereoTrackingConfig, TrackingResult

#: Pairs of the first trial (doubled while neither tracker tracked anything).
PREFIX_PAIRS = 90
#: The trackers tried, in tie-break order.
CANDIDATES = ("colour", "foreground")
#: Pairs between two looks at the trials' counts (whether one has already won, :func:`settled`).
CHECK_EVERY = 10
#: :func:`clearly_won`: pairs a trial has recorded without tracking any, and pairs the other has
#: tracked meanwhile.
CLEAR_AFTER, CLEAR_LEAD = 30, 20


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


def _rank(f: TrialFigures) -> tuple[int, int]:
    return (-f.tracked, CANDIDATES.index(f.segmentation))


def settled(tracked: tuple[int, int], recorded: tuple[int, int], target: int) -> bool:
    """Whether one trial has already won the prefix of ``target`` pairs: it has tracked more pairs
    than the other could reach even if that one tracked every pair it has not recorded yet (the
    choice at ``target`` would be the same, so the trial can stop here)."""
    (ta, tb), (ra, rb) = tracked, recorded
    return ta > tb + target - rb or tb > ta + target - ra


def clearly_won(tracked: tuple[int, int], recorded: tuple[int, int]) -> bool:
    """Whether one trial has clearly lost (a heuristic, see the module docstring).

    Parameters
    ----------
    tracked : (int, int)
        ``TRACKED`` pairs of the two trials so far.
    recorded : (int, int)
        Pairs each trial has recorded so far (a trial still buffering its first pairs to find the
        hand has recorded none, so it is never written off before it has looked).

    Returns
    -------
    bool
        One trial has recorded at least :data:`CLEAR_AFTER` pairs and tracked none of them while
        the other has tracked at least :data:`CLEAR_LEAD`.
    """
    (ta, tb), (ra, rb) = tracked, recorded
    return (ta == 0 and ra >= CLEAR_AFTER and tb >= CLEAR_LEAD) or (
        tb == 0 and rb >= CLEAR_AFTER and ta >= CLEAR_LEAD)


def _reason(best: TrialFigures, other: TrialFigures) -> str:
    why = "more tracked pairs" if best.tracked != other.tracked else "same tracked pairs, colour preferred"
    return (f"auto: {best.segmentation} ({why}: {best.segmentation} tracked {best.tracked} of "
            f"{best.pairs} first pairs, median epipolar {best.median_epipolar_px:.2f} px; "
            f"{other.segmentation} {other.tracked} of {other.pairs}, {other.median_epipolar_px:.2f} px)")


class _Trial:
    """One tracker's session fed pair by pair in its own thread; what it reports to ``on_frame``
    kept until it is known whether it won (only when something watches the frames)."""

    def __init__(self, source: StereoSource, rig: StereoRig, config: StereoTrackingConfig,
                 segmentation: str, watched: bool) -> None:
        from trajsig.capture.stereo_tracking import StereoTrackingSession

        self.segmentation, self.rig = segmentation, rig
        self.seen: list[tuple[Any, ...]] = []
        feed = FrameFeed()
        keep = (lambda *a: self.seen.append(a)) if watched else None
        self.session = StereoTrackingSession(FedSource(source, feed),
                                             rig, dataclasses.replace(config, segmentation=segmentation),
                                             on_frame=keep)
        self.run = FedRun(self.session.run, feed)

    def failed_early(self) -> bool:
        """The session ended with an error before recording a pair (sizes, no frames)."""
        return self.run.feed.done and self.run.error is not None and not len(self.session.records)

    def _tracked_mask(self) -> np.ndarray:
        """(pairs,) bool: which recorded pairs are ``TRACKED``."""
        return self.session.records.column("status") == TrackStatus.TRACKED

    def tracked(self) -> int:
        """``TRACKED`` pairs recorded so far."""
        return int(np.sum(self._tracked_mask()))

    def figures(self) -> TrialFigures:
        """Figures of the pairs recorded so far (call while the session waits or after it ended)."""
        from trajsig.capture.stereo_tracking import records_to_trajectory

        rec = self.session.records
        ok = self._tracked_mask()
        epi = np.nan
        if ok.any():
            tj = records_to_trajectory(rec, self.rig, refine=False)
            epi = float(np.nanmedian(tj.columns["epipolar_err_px"][ok]))
        return TrialFigures(self.segmentation, len(rec), int(ok.sum()), epi)

    def hand_over(self, progress: Callable[[int], None] | None, on_frame: Callable[..., None] | None) -> None:
        """The winner goes on as the real run: report the pairs so far, then every pair."""
        if progress is not None:
            progress(len(self.session.records))
        if on_frame is not None:
            for args in self.seen:
                on_frame(*args)
        self.seen = []
        self.session.progress, self.session.on_frame = progress, on_frame


def _quit(trials: list[_Trial]) -> None:
    """Stop every session still running (the reader failed or the trial is over)."""
    for t in trials:
        if not t.run.feed.done:
            t.run.feed.stop()
        t.run.join()


def choose_and_track(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig,
                     progress: Callable[[int], None] | None = None,
                     on_frame: Callable[..., None] | None = None,
                     on_choice: Callable[[str], None] | None = None, prefix: int = PREFIX_PAIRS
                     ) -> tuple[SegmentationChoice, TrackingResult]:
    """Run both trackers on the first ``prefix`` pairs (doubling while neither tracks anything),
    choose, stop the loser and let the winner track the rest (see the module docstring).

    ``on_choice`` is told the choice in words (:attr:`SegmentationChoice.reason`) before the winner
    reports any pair to ``on_frame`` (a message for the user, the debug video's title).

    Returns
    -------
    (choice, the winner's result)

    Raises
    ------
    CaptureError
        A trial that fails before its first pair (frame sizes, no frames), or the winner's own
        error (no hand found in the whole recording).
    """
    if prefix < 1:
        raise CaptureError("the segmentation trial needs at least one pair")
    trials = [_Trial(source, rig, config, s, on_frame is not None) for s in CANDIDATES]
    it = iter(source)
    try:
        ended, n, target = False, 0, prefix
        while True:
            fr = next(it, None)
            if fr is None:
                ended = True
                break
            for t in trials:
                t.run.feed.give(fr)
            n += 1
            early = next((t for t in trials if t.failed_early()), None)
            if early is not None:
                raise early.run.error
            if n == target or n % CHECK_EVERY == 0:
                for t in trials:
                    t.run.feed.wait_idle()
                counts = (trials[0].tracked(), trials[1].tracked())
                recorded = (len(trials[0].session.records), len(trials[1].session.records))
                if settled(counts, recorded, target) or clearly_won(counts, recorded):
                    break
                if n == target:
                    if any(counts):
                        break
                    target *= 2
        if ended:
            for t in trials:
                t.run.feed.end()
                t.run.join()
        figures = [t.figures() for t in trials]
        ranked = sorted(zip(figures, trials, strict=True), key=lambda ft: _rank(ft[0]))
        (best, winner), (other, loser) = ranked
        _quit([loser])
        choice = SegmentationChoice(best.segmentation, tuple(figures), _reason(best, other))
        if on_choice is not None:
            on_choice(choice.reason)
        winner.hand_over(progress, on_frame)
        if not ended:
            for fr in it:
                if winner.run.feed.done:
                    break
                winner.run.feed.give(fr)
            winner.run.feed.end()
        winner.run.join()
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()
        _quit(trials)
    err = winner.run.error
    if err is not None and not isinstance(err, FeedStopped):
        raise err
    return choice, winner.run.value


def track_auto(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig,
               progress: Callable[[int], None] | None = None,
               on_frame: Callable[..., None] | None = None,
               on_choice: Callable[[str], None] | None = None) -> TrackingResult:
    """Track the whole recording with the tracker :func:`choose_and_track` chooses."""
    choice, res = choose_and_track(source, rig, config, progress, on_frame, on_choice)
    return dataclasses.replace(res, segmentation=choice.chosen, segmentation_reason=choice.reason)
