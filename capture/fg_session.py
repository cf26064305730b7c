"""Stereo tracking with the foreground-first palm trackers (a hand with its forearm).

Used by :class:`capture.stereo_tracking.StereoTrackingSession` when the colour detector cannot
confirm a compact moving skin blob in both views (a forearm, a skin-toned scene, a late entry) or
when asked for. Each view's background is learnt from frames spread over the whole recording
(:mod:`capture.background_frames`; a live stream: over the pairs it buffered), a median from which
a hand that moves at all over the recording is absent; then every pair, buffered ones first, is
tracked:

- each view's :class:`capture.fg_tracker.ForegroundViewTracker` lists palm candidates (near the
  prediction while tracking, from the whole half-resolution frame while lost);
- the pair is the one within the epipolar tolerance (:func:`capture.gating.epipolar_gate_px`:
  the rig's accuracy and the palm size) that is nearest the two predictions; a view that has just
  found the hand again is therefore bound to the other view's epipolar line at once (back in one
  frame), and both views re-acquire jointly when both are lost;
- without a consistent pair a tracking view keeps its nearest candidate for one frame (the pair
  is recorded with status ``EPIPOLAR``, not triangulated), then both views are lost;
- a backward pass (:mod:`capture.backfill`, shared with the colour tracker): once the pair is
  found again in two successive frames after lost ones (the first lock included: frame 0, frames
  before the hand entered the second view), copies of the two trackers run back in time through
  the lost frames just before (latest first, at most :data:`capture.backfill.BACK_PAIRS`), each
  predicted from the track's own next palms, and replace their records while the pair is found
  there; the first pair not found ends the pass (no re-acquisition backwards), so a frame where
  the hand is hidden stays lost. The debug video and ``on_frame`` show the forward pass;
  ``traj.csv`` has the backward pass's pairs too.

Views are independent until the pair is found: the hand may enter one view late.

The two views' per-frame work (:meth:`~capture.fg_tracker.ForegroundViewTracker.observe`, then
:meth:`~capture.fg_tracker.ForegroundViewTracker.commit`) runs in two threads by default
(``parallel_views``; OpenCV releases the GIL): each view's tracker has its own state, so the
result is the same as one after the other (tested), only the wall time differs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np
from trajsig.capture.backfill import BackwardPass
from trajsig.capture.background_frames import spread_pair
from trajsig.capture.errors import CaptureError
from trajsig.capture.fg_tracker import ForegroundTrackerConfig, ForegroundViewTracker
from trajsig.capture.gating import epipolar_gate_px
from trajsig.capture.hand_region import PalmCandidate
from trajsig.capture.pairing import epipolar_error_matrix
from trajsig.capture.sources import StereoFrame

if TYPE_CHECKING:
    from trajsig.capture.stereo_tracking import StereoTrackingSession

#: Largest ratio between the two views' palm radii of one pair (similar distances to the hand).
RADIUS_RATIO_MAX = 2.0
#: A pair with a weak template match (:attr:`capture.hand_region.PalmCandidate.weak`) costs as
#: much more as one palm radius of distance from the prediction: a palm of the foreground that
#: pairs within about a radius of it is taken instead, so that it renews the template (a weak
#: match only carries the old template on, which decays and drifts: the 60-pair skin-room scene
#: went 2.13 -> 3.87 mm without this), while a pair elsewhere (the fingers of a palm whose outline
#: is cut, ~2 radii away in both views) does not win over the palm's own look.
WEAK_COST = 1.0


class ForegroundStereo:
    """Pairs the two views' foreground palm trackers frame by frame and records into ``session``.

    Parameters
    ----------
    session : StereoTrackingSession
        Gives the rig, the tolerance, the status and the record table.
    buffer : list of StereoFrame
        The first pairs, to learn the backgrounds from.
    config : ForegroundTrackerConfig, optional
    parallel_views : bool
        Run the right view's per-frame work in a worker thread while the calling thread does the
        left view's (the same result; see the module docstring).
    spread_background : bool
        Learn each view's background from frames spread over the whole recording when the source
        is a recorded file or scene (:mod:`capture.background_frames`); else (and for a live
        stream) from ``buffer``.
    """

    def __init__(self, session: StereoTrackingSession, buffer: list[StereoFrame],
                 config: ForegroundTrackerConfig | None = None, parallel_views: bool = True,
                 spread_background: bool = True) -> None:
        self.session = session
        lefts = [f.left for f in buffer if f.left is not None]
        rights = [f.right for f in buffer if f.right is not None]
        if not lefts or not rights:
            raise CaptureError("no readable frame in the first pairs of one of the streams")
        sl, sr = self._spread(session.source, buffer) if spread_background else (None, None)
        self.views = (ForegroundViewTracker(lefts, config, sl), ForegroundViewTracker(rights, config, sr))
        self._n_epi_fail = 0
        self._found = False
        self.back = BackwardPass()
        self.parallel_views = parallel_views
        self._worker: ThreadPoolExecutor | None = None

    @staticmethod
    def _spread(source: object, buffer: list[StereoFrame]
                ) -> tuple[list[np.ndarray] | None, list[np.ndarray] | None]:
        """Each view's frames to learn the background from, spread over the whole recording
        (:mod:`capture.background_frames`; the buffered pairs are not read again); a live stream
        has none (the buffer is used)."""
        got = spread_pair(source, have=buffer)
        return got if got is not None else (None, None)

    def run(self, frames: Iterable[StereoFrame]) -> None:
        """Track and record every pair of ``frames``."""
        if self.parallel_views:
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fg-right-view")
        try:
            for fr in frames:
                self.step(fr)
        finally:
            if self._worker is not None:
                self._worker.shutdown()
                self._worker = None

    def _both_views(self, left: Callable[[], object], right: Callable[[], object]) -> tuple:
        """``(left(), right())``: the right one in the worker thread while the left one runs here
        (one after the other without a worker)."""
        if self._worker is None:
            return left(), right()
        fut = self._worker.submit(right)
        try:
            a = left()
        finally:
            b = fut.result()
        return a, b

    def step(self, fr: StereoFrame) -> None:
        """Track one pair and record it (and run the backward pass when the pair is locked)."""
        s = self.session
        (ol, orr), (a, b) = self._pair(fr)
        if a is not None and b is not None and not self._found:
            self._found = True
            s.init_frame, s.init_rois = fr.index, (a.box, b.box)
        status = s.status_of(fr, ol, orr)
        row = len(s.records)
        s.record(fr, ol, orr, status)
        if self.back.lock_reached(row, fr, status):
            self.backward()

    def _pair(self, fr: StereoFrame) -> tuple[tuple, tuple[PalmCandidate | None, PalmCandidate | None]]:
        """Observe, choose and commit one pair: ((left, right) observations, chosen candidates)."""
        vl, vr = self.views
        cl, cr = self._both_views(lambda: vl.observe(fr.left), lambda: vr.observe(fr.right))
        a, b = self.choose(cl, cr)
        paired = self._n_epi_fail == 0 and a is not None and b is not None
        if paired:
            for v, cd in zip(self.views, (a, b), strict=True):
                if cd.from_template:
                    v.template.paired()
        why_l, why_r = self._loss_reason(a, cl, cr), self._loss_reason(b, cr, cl)
        # a view's template match is confirmed by the other view's hand seen in its foreground
        conf_l, conf_r = paired and self._anchored(b, cr), paired and self._anchored(a, cl)
        ol, orr = self._both_views(lambda: vl.commit(a, why_l, paired, conf_l),
                                   lambda: vr.commit(b, why_r, paired, conf_r))
        return (ol, orr), (a, b)

    @staticmethod
    def _anchored(chosen: PalmCandidate | None, own: list[PalmCandidate]) -> bool:
        """The view's chosen palm is a palm of its foreground, or a template match within half a
        palm radius of one of the view's palms of the foreground this frame."""
        if chosen is None:
            return False
        if not chosen.from_template:
            return True
        return any(not c.from_template and float(np.hypot(*(c.centre - chosen.centre))) <= 0.5 * chosen.radius
                   for c in own)

    def backward(self) -> None:
        """The backward pass (see the module docstring) through the lost pairs kept, latest first;
        their records are replaced while the pair is found. The trackers themselves are not
        changed (copies run backwards)."""
        ahead, n_fail = self.views, self._n_epi_fail
        self.views = (ahead[0].reversed_in_time(), ahead[1].reversed_in_time())
        self._n_epi_fail = 0
        try:
            self.back.run(self.session, lambda fr: self._pair(fr)[0])
        finally:
            self.views, self._n_epi_fail = ahead, n_fail

    @staticmethod
    def _loss_reason(chosen: PalmCandidate | None, own: list[PalmCandidate], other: list[PalmCandidate]
                     ) -> str:
        """Why a view with candidates has none chosen ("" otherwise: the view's own tests failed)."""
        if chosen is not None or not own:
            return ""
        if not other:
            return f"{len(own)} candidate(s), none in the other view"
        return f"{len(own)} candidate(s), no epipolar/size match in the other view"

    def _tol(self, a: PalmCandidate, b: PalmCandidate) -> float:
        user = self.session.cfg.epipolar_tol_px
        return user if user is not None else epipolar_gate_px(self.session.rig, (a.radius, b.radius))

    def _best_pair(self, cl: list[PalmCandidate], cr: list[PalmCandidate], errs: np.ndarray,
                   preds: list[np.ndarray | None], refs: list[float]
                   ) -> tuple[PalmCandidate, PalmCandidate] | None:
        """The pair within the epipolar tolerance and radius ratio nearest both predictions
        (``errs``: (len(cl), len(cr)) epipolar distances, px), at most one of them a weak template
        match; None when no pair passes."""
        best, best_cost = None, np.inf
        for i, a in enumerate(cl):
            for j, b in enumerate(cr):
                if a.weak and b.weak:
                    # two weak matches do not vouch for each other (with the hand gone, both
                    # patches still match the scene they were cut with at 0.65-0.75)
                    continue
                if not 1 / RADIUS_RATIO_MAX <= a.radius / b.radius <= RADIUS_RATIO_MAX:
                    continue
                tol = self._tol(a, b)
                e = float(errs[i, j])
                if e > tol:
                    continue
                cost = e / tol + WEAK_COST * (a.weak or b.weak)
                for cd, p, r in ((a, preds[0], refs[0]), (b, preds[1], refs[1])):
                    if p is not None and np.isfinite(r):
                        cost += float(np.hypot(*(cd.centre - p))) / r
                if cost < best_cost:
                    best, best_cost = (a, b), cost
        return best

    def choose(self, cl: list[PalmCandidate], cr: list[PalmCandidate]
               ) -> tuple[PalmCandidate | None, PalmCandidate | None]:
        """The pair of this frame: epipolar-consistent and nearest the predictions (see the module
        docstring); (None, None) or one view's candidate alone otherwise."""
        rig = self.session.rig
        preds = [v.predict() if v.tracking else None for v in self.views]
        refs = [v.reference_radius for v in self.views]
        cl, cr = cl[:4], cr[:4]
        errs = epipolar_error_matrix(rig, np.array([a.centre for a in cl]).reshape(-1, 2),
                                     np.array([b.centre for b in cr]).reshape(-1, 2))
        best = self._best_pair(cl, cr, errs, preds, refs)
        if best is not None:
            self._n_epi_fail = 0
            return best
        self._n_epi_fail += 1
        if self._n_epi_fail >= 2:
            return None, None
        # No consistent pair: at least one view is wrong. The view still locked (its best
        # candidate the nearer to its own prediction, within one palm radius of it) keeps its
        # candidate for this frame; the other is lost, so its wrong palm does not become the
        # prediction it is searched from next (re-acquired on the locked view's epipolar line).
        keep: list[PalmCandidate | None] = [None, None]
        off = [np.inf, np.inf]
        for i, (v, cands, p, r) in enumerate(zip(self.views, (cl, cr), preds, refs, strict=True)):
            if cands and v.tracking and p is not None and np.isfinite(r):
                off[i] = float(np.hypot(*(cands[0].centre - p))) / r
        i = int(np.argmin(off))
        if off[i] <= 1.0:
            keep[i] = (cl, cr)[i][0]
        return keep[0], keep[1]
