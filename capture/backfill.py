"""The backward pass shared by both stereo trackers: frames lost before a lock, tracked again.

Each stereo tracker (:class:`capture.stereo_tracking.StereoTrackingSession`'s colour path and
:class:`capture.fg_session.ForegroundStereo`) tells a :class:`BackwardPass` every pair it records.
The pass keeps the lost pairs (their record row and frames, at most :data:`BACK_PAIRS`); once the
pair is tracked in two successive frames after lost ones (the first lock included: frame 0, frames
before the hand entered the second view), the tracker runs copies of its view trackers back in
time (:func:`capture.tracker_types.mirrored_history`) through those lost pairs, latest first, and
the pass replaces their records while the pair is found there. The first pair not found ends the
pass (no re-acquisition backwards), so a frame where the hand is hidden stays lost. A single
tracked pair between lost ones is no lock: the lost pairs before it are dropped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from trajsig.capture.sources import StereoFrame
from trajsig.capture.status import TrackStatus
from trajsig.capture.tracker_types import Observation

if TYPE_CHECKING:
    from trajsig.capture.stereo_tracking import StereoTrackingSession

#: Most lost pairs kept for the backward pass (the frames are held: ~3 MB per 720x720 colour pair).
BACK_PAIRS = 30

#: Tracks one pair with the time-reversed view trackers: (left, right) observations.
PairTracker = Callable[[StereoFrame], tuple[Observation, Observation]]


class BackwardPass:
    """The lost pairs since the last lock and the pass back through them (module docstring)."""

    def __init__(self, max_pairs: int = BACK_PAIRS) -> None:
        self._lost: deque[tuple[int, StereoFrame]] = deque(maxlen=max_pairs)  # (record row, pair)
        self._locked = 0               # pairs tracked in a row
        self.n_back = 0                # pairs recovered by the passes so far

    def lock_reached(self, row: int, fr: StereoFrame, status: TrackStatus) -> bool:
        """Note the pair recorded at ``row`` with ``status``; True when it completes a lock (the
        second tracked pair in a row) with lost pairs kept before it: run :meth:`run` now."""
        if status != TrackStatus.TRACKED:
            if self._locked == 1:
                self._lost.clear()     # one tracked pair between lost ones: not a lock
            self._locked = 0
            self._lost.append((row, fr))
            return False
        self._locked += 1
        return self._locked == 2 and bool(self._lost)

    def run(self, session: StereoTrackingSession, track_back: PairTracker) -> int:
        """Track the kept lost pairs with ``track_back``, latest first, replacing the records of
        ``session`` while the pair is ``TRACKED``; returns the number of pairs recovered."""
        n = 0
        try:
            while self._lost:
                row, fr = self._lost.pop()
                if fr.left is None or fr.right is None:
                    break
                ol, orr = track_back(fr)
                status = session.status_of(fr, ol, orr)
                if status != TrackStatus.TRACKED:
                    break
                session.records.replace(row, session.frame_record(fr, ol, orr, status))
                n += 1
        finally:
            self._lost.clear()
        self.n_back += n
        return n
