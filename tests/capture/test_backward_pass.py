"""The foreground tracker's backward pass (capture.fg_session, fg_tracker.reversed_in_time) and the
record table's row replacement it uses."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.hand_region import PalmCandidate
from trajsig.capture.records import FrameRecord, RecordTable
from trajsig.capture.status import TrackStatus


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
