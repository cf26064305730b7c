"""Each video decoded once (capture.frame_store, capture.background_frames.decoded_once): the store
hands over every frame in order and keeps the pinned ones, never holds more than its budget (and
then says it cannot give a frame instead of waiting for ever), passes the decoder's error on; a
foreground or `auto` run opens each video once and tracks exactly what the run that reads the
background frames from the file a second time tracks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trajsig.capture.background_frames as bf
import trajsig.capture.sources as sources
from test_arm_scene import _scene as arm_scene
from trajsig.capture.errors import CaptureError
from trajsig.capture.frame_store import FrameStore
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo


def _items(n: int, made: list[int] | None = None, fail_at: int | None = None):
    for k in range(n):
        if k == fail_at:
            raise CaptureError("frame cannot be decoded")
        if made is not None:
            made.append(k)
        yield k, k / 30.0, np.full((10, 10), k, np.uint8)       # 100 bytes each


def test_the_store_hands_over_every_frame_and_keeps_the_pinned_ones() -> None:
    store = FrameStore(_items(30), budget=10 ** 6, pinned={0, 10, 29})
    got = list(store.stream())
    assert [k for k, _, _ in got] == list(range(30))
    assert all(int(f[0, 0]) == k for k, _, f in got)
    kept = store.frames([10, 29])
    assert kept is not None and [int(f[0, 0]) for f in kept] == [10, 29]
    assert store.frames([5]) is None                            # handed over and dropped


def test_the_store_holds_at_most_its_budget() -> None:
    made: list[int] = []
    store = FrameStore(_items(100, made), budget=1000, pinned={99})
    # nobody takes frames: the decoding stops at 10 frames, so frame 99 cannot be given
    assert store.frames([99]) is None
    assert len(made) <= 11
    got = [k for k, _, _ in store.stream()]
    assert got == list(range(100))
    kept = store.frames([99])
    assert kept is not None and int(kept[0][0, 0]) == 99


def test_the_decoders_error_reaches_the_consumer_where_it_happened() -> None:
    store = FrameStore(_items(20, fail_at=5), budget=10 ** 6, pinned={0})
    seen = []
    with pytest.raises(CaptureError, match="cannot be decoded"):
        for k, _, _ in store.stream():
            seen.append(k)
    assert seen == [0, 1, 2, 3, 4]
    assert store.frames([0]) is None


@pytest.fixture(scope="module")
def arm_videos(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path, Path]:
    """The 480x480 skin-room forearm scene (36 pairs) as two MJPG videos."""
    import cv2

    sc = arm_scene(room=True)
    d = tmp_path_factory.mktemp("arm")
    paths = d / "left.avi", d / "right.avi"
    mjpg = cv2.VideoWriter_fourcc(*"MJPG")
    writers = [cv2.VideoWriter(str(p), mjpg, 30.0, (480, 480), True) for p in paths]
    for k in range(sc.config.n_frames):
        for w, img in zip(writers, sc.render(k), strict=True):
            w.write(img)
    for w in writers:
        w.release()
    return sc, *paths


def _counting_opens(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    opened: list[str] = []
    real = sources.open_video

    def counting(path: str) -> object:
        opened.append(Path(path).name)
        return real(path)

    monkeypatch.setattr(sources, "open_video", counting)
    monkeypatch.setattr(bf, "open_video", counting)
    return opened


def _run(sc: object, left: Path, right: Path, **kw: object) -> object:
    # 12 buffered pairs: most of the 15 background frames lie beyond them and are read
    cfg = StereoTrackingConfig(init_frames=12, **kw)
    return track_stereo(StereoSource(open_source(left), open_source(right)), sc.rig, cfg)


def test_a_foreground_run_decodes_each_video_once_with_the_same_records(
        arm_videos: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    sc, left, right = arm_videos
    opened = _counting_opens(monkeypatch)
    once = _run(sc, left, right, segmentation="foreground")
    assert sorted(opened) == ["left.avi", "right.avi"]
    opened.clear()
    twice = _run(sc, left, right, segmentation="foreground", keep_decoded_mb=0)
    assert sorted(opened) == ["left.avi", "left.avi", "right.avi", "right.avi"]
    a, b = once.trajectory, twice.trajectory
    assert np.sum(np.all(np.isfinite(a.xyz), axis=1)) >= 0.45 * sc.visible.all(axis=1).sum()
    np.testing.assert_array_equal(a.xyz, b.xyz)
    for k in ("status", "u_left", "v_left", "u_right", "v_right", "area_left", "area_right"):
        np.testing.assert_array_equal(a.columns[k], b.columns[k])


def test_auto_decodes_each_video_once(arm_videos: tuple, monkeypatch: pytest.MonkeyPatch) -> None:
    sc, left, right = arm_videos
    opened = _counting_opens(monkeypatch)
    res = _run(sc, left, right)
    assert res.segmentation == "foreground" and sorted(opened) == ["left.avi", "right.avi"]
    assert left.stat().st_size and open_source(left).keep is None     # nothing left behind


def test_a_recording_larger_than_the_budget_is_read_twice(arm_videos: tuple) -> None:
    _, left, right = arm_videos
    src = StereoSource(open_source(left), open_source(right))
    need = 36 * 480 * 480 * 3                                          # bytes per view
    with bf.decoded_once(src, need - 1):
        assert src.left.keep is None and src.right.keep is None
    with bf.decoded_once(src, need):
        assert src.left.keep is not None and src.right.keep is not None
        with bf.decoded_once(src, need):                                # nested: the outer one's
            assert src.left.keep is not None
        assert src.left.keep is not None
    assert src.left.keep is None and src.left.store is None


def test_the_budget_is_capped_by_the_memory_available(arm_videos: tuple,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A recording that fits the configured budget but not a quarter of the available memory
    (a small machine, other runs beside it) is read twice instead of being kept."""
    import collections

    import psutil

    _, left, right = arm_videos
    need = 36 * 480 * 480 * 3                                          # bytes per view
    mem = collections.namedtuple("mem", "available")
    monkeypatch.setattr(psutil, "virtual_memory", lambda: mem(4 * need - 4))
    assert bf.memory_cap() == need - 1
    src = StereoSource(open_source(left), open_source(right))
    with bf.decoded_once(src, 1 << 40):
        assert src.left.keep is None and src.right.keep is None
    monkeypatch.setattr(psutil, "virtual_memory", lambda: mem(4 * need))
    with bf.decoded_once(src, 1 << 40):
        assert src.left.keep is not None and src.right.keep is not None
        assert src.left.keep[0] == need                                # the cap is the budget
