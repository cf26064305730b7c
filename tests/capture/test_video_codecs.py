"""Inter-frame codecs read as videos: what OpenCV's bundled FFmpeg can write here is read back
frame for frame (count, size, content). H.264 (avc1/H264/X264) cannot be written by this build (no
usable H.264 encoder); its test runs wherever one can, and is skipped with that reason otherwise."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from trajsig.capture.sources import VideoFileSource, open_source

N, W, H = 12, 160, 120


def _frames() -> list[np.ndarray]:
    out = []
    for k in range(N):
        img = np.full((H, W, 3), (40, 90, 140), np.uint8)
        cv2.circle(img, (20 + 10 * k, 60), 12, (120, 160, 230), -1)
        out.append(img)
    return out


def _write(path: Path, fourcc: str) -> bool:
    wr = cv2.VideoWriter(str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), 30.0, (W, H), True)
    if not wr.isOpened():
        return False
    for f in _frames():
        wr.write(f)
    wr.release()
    return path.exists() and path.stat().st_size > 0


def _check_read_back(path: Path) -> None:
    src = open_source(path)
    assert isinstance(src, VideoFileSource) and src.fps == pytest.approx(30.0)
    got = list(src)
    assert [g[0] for g in got] == list(range(N))
    for k, (_, _, img) in enumerate(got):
        assert img.shape == (H, W, 3)
        # lossy, but frame k (not a repeated or reordered one) has the disc where it was drawn
        ys, xs = np.nonzero(img[:, :, 2] > 185)
        assert abs(xs.mean() - (20 + 10 * k)) < 1.0 and abs(ys.mean() - 60) < 1.0


@pytest.mark.parametrize("fourcc,ext", [("mp4v", "mp4"), ("VP90", "mkv"), ("MJPG", "avi")])
def test_writable_codecs_read_back(tmp_path: Path, fourcc: str, ext: str) -> None:
    p = tmp_path / f"v.{ext}"
    assert _write(p, fourcc), f"OpenCV {cv2.__version__} could write {fourcc} before"
    _check_read_back(p)


@pytest.mark.parametrize("fourcc", ["avc1", "H264", "X264"])
def test_h264_reads_where_it_can_be_written(tmp_path: Path, fourcc: str) -> None:
    p = tmp_path / "v.mp4"
    if not _write(p, fourcc):
        pytest.skip(f"OpenCV {cv2.__version__}'s FFmpeg cannot write H.264 ({fourcc}) on this machine")
    _check_read_back(p)
