"""Frames spread over a whole recording for the background (capture.background_frames): the
frames a video gives by seeking are the ones it gives when read through, a live source has none,
the spread frames take the layout (grey or colour) of the frames already buffered, and the
foreground tracker's size memory rejects a blob far larger than every palm seen."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import trajsig.capture.background_frames as bf
from trajsig.capture.background_frames import _video_frames, spread_frames, spread_indices, spread_pair
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.sources import StereoSource, open_source


def test_spread_indices_cover_the_recording() -> None:
    assert spread_indices(378).tolist()[:3] == [0, 27, 54] and spread_indices(378)[-1] == 377
    assert len(spread_indices(378)) == 15
    assert spread_indices(5).tolist() == [0, 1, 2, 3, 4]
    assert spread_indices(0).size == 0


def _video(path: Path, n: int) -> list[np.ndarray]:
    """An MJPG video of ``n`` 64x48 frames, each with a bar at a frame-dependent place; the
    frames as read back sequentially."""
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48), True)
    for k in range(n):
        img = np.full((48, 64, 3), 90, np.uint8)
        img[:, 2 * k:2 * k + 3] = (30, 160, 220)
        wr.write(img)
    wr.release()
    return [f for _, _, f in open_source(path)]


def test_video_frames_by_seeking_equal_the_frames_read_through(tmp_path: Path) -> None:
    n = 29
    seq = _video(tmp_path / "a.avi", n)
    src = open_source(tmp_path / "a.avi")
    got = spread_frames(src, n)
    assert got is not None and len(got) == 15
    for i, f in zip(spread_indices(n), got, strict=True):
        np.testing.assert_array_equal(f, seq[i])
    # reached by grab() instead of seeks (the choice when a seek costs more than the gap)
    for f, g in zip(_video_frames(str(tmp_path / "a.avi"), spread_indices(n), seek=False), got, strict=True):
        np.testing.assert_array_equal(f, g)
    pair = spread_pair(StereoSource(src, open_source(tmp_path / "a.avi")))
    assert pair is not None and all(len(v) == 15 for v in pair)


def test_h264_is_read_through_by_grabbing_with_the_same_frames(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    """Session 12: a long-GOP codec is not sought (a seek decodes from the keyframe before it): grab() only,
    and the frames are those read through; MJPG (every frame a keyframe) is still sought."""
    from h264_video import write_h264

    n = 40
    frames = []
    for k in range(n):
        img = np.full((48, 64, 3), 90, np.uint8)
        img[:, k:k + 3] = (30, 160, 220)
        frames.append(img)
    path = write_h264(tmp_path / "a.mp4", frames)
    _video(tmp_path / "b.avi", 300)
    assert not bf._intra_only(cv2.VideoCapture(str(path)))
    assert bf._intra_only(cv2.VideoCapture(str(tmp_path / "b.avi")))
    seq = [f for _, _, f in open_source(path)]
    sets = []

    class Capture:
        """cv2.VideoCapture whose ``set`` calls are recorded (wrapped, not subclassed)."""

        def __init__(self, path: str) -> None:
            self._cap = cv2.VideoCapture(path)

        def set(self, prop: int, value: float) -> bool:
            sets.append(prop)
            return self._cap.set(prop, value)

        def __getattr__(self, name: str) -> object:
            return getattr(self._cap, name)

    monkeypatch.setattr(bf, "open_video", Capture)   # bf's reader, with the recording capture
    got = bf._video_frames(str(path), spread_indices(n))
    assert cv2.CAP_PROP_POS_FRAMES not in sets                   # no seek
    assert len(got) == 15
    for i, f in zip(spread_indices(n), got, strict=True):
        np.testing.assert_array_equal(f, seq[i])
    bf._video_frames(str(tmp_path / "b.avi"), spread_indices(300))
    assert cv2.CAP_PROP_POS_FRAMES in sets                       # MJPG: sought


def test_a_live_or_unknown_length_source_has_none(tmp_path: Path) -> None:
    class Live:
        n_frames = None

    assert spread_frames(Live(), 100) is None
    _video(tmp_path / "b.avi", 4)
    assert spread_frames(open_source(tmp_path / "b.avi"), None) is None
    assert spread_frames(open_source(tmp_path / "b.avi"), 2) is None


@pytest.mark.parametrize(("radius", "ok"), [(24.0, True), (13.0, True), (11.0, False), (49.0, False),
                                            (80.0, False)])
def test_size_memory_after_a_long_loss(radius: float, ok: bool) -> None:
    """With no running reference (forgotten after a long loss) a palm must lie within 0.5-2 x the
    median of the radii paired so far: a card in front of the hand (3 x) is not it."""
    trk = ForegroundViewTracker([np.zeros((48, 64, 3), np.uint8)] * 3)
    assert trk._plausible_size(80.0, float("nan"))          # nothing paired yet: any size
    trk._sizes.extend([23.0, 24.0, 25.0, 24.5, 23.5])
    assert trk._plausible_size(radius, float("nan")) is ok
    assert trk._plausible_size(24.0, 24.0) and not trk._plausible_size(40.0, 24.0)


def test_a_wrong_frame_count_gives_real_frames_only(tmp_path: Path) -> None:
    """A container that states too many frames: the targets past the end are not read (no
    invented or repeated frame); a count too small spreads over the part it names."""
    seq = _video(tmp_path / "c.avi", 29)
    src = open_source(tmp_path / "c.avi")
    got = spread_frames(src, 100)
    assert got is not None
    assert len(got) == len([i for i in spread_indices(100) if i < 29])
    for i, f in zip([i for i in spread_indices(100) if i < 29], got, strict=True):
        np.testing.assert_array_equal(f, seq[i])
    short = spread_frames(src, 10)
    assert short is not None and len(short) == 10


def test_spread_frames_take_the_buffered_frames_layout(tmp_path: Path) -> None:
    """A grey-looking room whose first frames hold a coloured object: the video source decides
    colour from frame 0, the spread frames read later look grey. They must come back in the
    buffer's layout (mixed layouts crashed the foreground tracker: review rev10b, finding 1)."""
    n, path = 40, tmp_path / "g.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48), True)
    for k in range(n):
        img = np.full((48, 64, 3), 90, np.uint8)
        img[:, k:k + 3] = 200
        if k < 6:
            cv2.circle(img, (20, 20), 6, (60, 120, 220), -1)  # skin-coloured, then gone
        wr.write(img)
    wr.release()
    seq = [f for _, _, f in open_source(path)]
    assert seq[0].ndim == 3  # the source's own decision, from frame 0
    have = {k: seq[k] for k in range(8)}
    got = spread_frames(open_source(path), n, have=have)
    assert got is not None and len(got) == len(spread_indices(n))
    assert {f.ndim for f in got} == {3}
    ForegroundViewTracker(list(have.values()), spread=got)  # as fg_session builds it (it raised before)
    # and the other way: a grey buffer makes colour-looking spread frames grey
    grey_have = {k: cv2.cvtColor(seq[k], cv2.COLOR_BGR2GRAY) for k in range(8)}
    got = spread_frames(open_source(path), n, have=grey_have)
    assert got is not None and {f.ndim for f in got} == {2}
