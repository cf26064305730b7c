"""The backward pass of both stereo trackers (capture.backfill, fg_tracker/tracker.reversed_in_time)
and the record table's row replacement it uses."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from trajsig.capture.backfill import BackwardPass
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.hand_region import PalmCandidate
from trajsig.capture.records import FrameRecord, RecordTable
from trajsig.capture.sources import StereoFrame
from trajsig.capture.status import TrackStatus
from trajsig.capture.tracker import ViewTracker
from trajsig.capture.tracker_types import Observation


def _palm(x: float, y: float, r: float = 10.0) -> PalmCandidate:
    """A disk palm candidate at (x, y) px (no forearm)."""
    n = int(2 * r + 3)
    yy, xx = np.mgrid[0:n, 0:n]
    x0, y0 = int(x - r - 1), int(y - r - 1)
    disk = ((xx + x0 - x) ** 2 + (yy + y0 - y) ** 2 <= r * r).astype(np.uint8)
    return PalmCandidate(centre=np.array([x, y], float), radius=r, area=float(disk.sum()), arm=False,
                         box=(x0, y0, n, n), blob=disk, hand=disk, blob_origin=(x0, y0), entry=None)


def test_the_reversed_copy_predicts_the_frame_before_and_leaves_the_tracker_alone() -> None:
    frames = [np.full((120, 160, 3), 90, np.uint8)] * 5
    trk = ForegroundViewTracker(frames)
    for x in (40.0, 50.0, 60.0):               # frames 0, 1, 2: 10 px per frame to the right
        trk.observe(None)
        trk.commit(_palm(x, 60.0))
    twin = trk.reversed_in_time()
    twin.observe(None)                         # the frame before the last two: frame 0
    assert twin.predict() == pytest.approx([40.0, 60.0])
    twin.commit(_palm(41.0, 61.0))
    twin.observe(None)                         # "frame -1": on from the twin's own palms
    assert twin.predict() == pytest.approx([32.0, 62.0])
    trk.observe(None)                          # the tracker itself goes on forward: frame 3
    assert trk.predict() == pytest.approx([70.0, 60.0])
    assert trk.reference_radius == pytest.approx(10.0)


def _rec(frame: int, u: float, status: TrackStatus) -> FrameRecord:
    nan = float("nan")
    return FrameRecord(t=frame / 30, frame=frame, u_left=u, v_left=u, u_right=u, v_right=u, conf_left=1.0,
                       conf_right=1.0, area_left=0.0, area_right=0.0, radius_left=nan, radius_right=nan,
                       status=status)


def test_a_record_row_is_replaced_in_place() -> None:
    tab = RecordTable()
    for k in range(3):
        tab.add(_rec(k, float("nan"), TrackStatus.LOST_BOTH))
    tab.replace(1, _rec(1, 5.0, TrackStatus.TRACKED))
    assert list(tab.column("frame")) == [0, 1, 2]
    assert list(tab.column("status")) == [TrackStatus.LOST_BOTH, TrackStatus.TRACKED, TrackStatus.LOST_BOTH]
    assert tab.uv("left")[1] == pytest.approx([5.0, 5.0]) and np.isnan(tab.uv("left")[0]).all()
    with pytest.raises(IndexError):
        tab.replace(3, _rec(3, 1.0, TrackStatus.TRACKED))


def _disk_frame(x: float, y: float = 60.0) -> np.ndarray:
    """A 160 x 120 grey-green frame with a skin-coloured disk of radius 12 px at (x, y)."""
    img = np.full((120, 160, 3), (60, 120, 40), np.uint8)
    cv2.circle(img, (round(x), round(y)), 12, (90, 140, 220), -1)
    return img


def test_the_reversed_colour_tracker_runs_back_along_the_track() -> None:
    """CamShift tracker: frames 0, 1, 2 at x = 40, 50, 60; the copy's next frame is frame 0, the
    one after it "frame -1" (predicted at 30), while the tracker itself goes on to 70."""
    trk = ViewTracker()
    trk.initialise(_disk_frame(40.0), (26, 46, 28, 28))
    for x in (50.0, 60.0):
        assert not trk.update(_disk_frame(x)).lost
    twin = trk.reversed_in_time()
    assert twin.predict() == pytest.approx([50.0, 60.0], abs=0.5)      # its present: frame 1
    o = twin.update(_disk_frame(40.0))
    assert not o.lost and o.centre == pytest.approx([40.0, 60.0], abs=0.5)
    twin.update(None)                                                   # "frame -1", on backwards
    assert twin.predict() == pytest.approx([30.0, 60.0], abs=1.0)
    trk.update(None)                                                    # the tracker: frame 3
    assert trk.predict() == pytest.approx([70.0, 60.0], abs=0.5)


def test_reversing_leaves_the_forward_colour_tracker_alone() -> None:
    """reversed_in_time copies the tracker without its held proposal (stale for the copy) and
    leaves the tracker's own: its update() of the proposed frame reuses that measurement."""
    trk = ViewTracker()
    trk.initialise(_disk_frame(40.0), (26, 46, 28, 28))
    nxt = _disk_frame(50.0)
    assert trk.propose(nxt)
    held = trk._proposed
    twin = trk.reversed_in_time()
    assert trk._proposed is held and twin._proposed is None
    assert not trk.update(nxt).lost


class _Session:
    """What BackwardPass.run needs of a StereoTrackingSession: a record table, the status of a
    pair of observations and its record."""

    def __init__(self, n: int) -> None:
        self.records = RecordTable()
        for k in range(n):
            self.records.add(_rec(k, float("nan"), TrackStatus.LOST_BOTH))

    @staticmethod
    def status_of(fr: StereoFrame, ol: Observation, orr: Observation) -> TrackStatus:
        return TrackStatus.of_views(ol.lost, orr.lost)

    @staticmethod
    def frame_record(fr: StereoFrame, ol: Observation, orr: Observation, status: TrackStatus
                     ) -> FrameRecord:
        return _rec(fr.index, float(ol.centre[0]), status)


def _obs(u: float) -> Observation:
    c = np.array([u, u])
    return Observation(c, c, None, None, 1.0, 1.0, not np.isfinite(u), (0, 0, 0, 0))


def test_backward_pass_fills_lost_pairs_before_a_lock_until_the_first_miss() -> None:
    """Statuses L L L T L T T: the single T at 3 is no lock (rows 0-2 dropped); the lock at 6 runs
    back through row 4 only. Then L L T T with the tracker finding row 8 but not row 7."""
    L, T = TrackStatus.LOST_BOTH, TrackStatus.TRACKED
    ses = _Session(11)
    img = np.zeros((2, 2), np.uint8)
    frames = [StereoFrame(k, k / 30, img, img) for k in range(11)]
    back = BackwardPass()
    seen: list[int] = []

    def track(fr: StereoFrame):
        seen.append(fr.index)
        u = float("nan") if fr.index == 7 else 100.0 + fr.index
        return _obs(u), _obs(u)

    fired = []
    for k, st in enumerate([L, L, L, T, L, T, T, L, L, T, T]):
        if back.lock_reached(k, frames[k], st):
            fired.append(k)
            back.run(ses, track)
    assert fired == [6, 10]
    assert seen == [4, 8, 7]                      # latest first; the miss at 7 ends the pass
    st = ses.records.column("status")
    assert [int(st[k]) for k in (4, 8)] == [T, T] and [int(st[k]) for k in (0, 1, 2, 7)] == [L] * 4
    assert ses.records.uv("left")[8][0] == pytest.approx(108.0)
    assert back.n_back == 2
