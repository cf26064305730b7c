"""Inter-frame codecs read as videos: what OpenCV's bundled FFmpeg can write here is read back
frame for frame (count, size, content). H.264 (avc1/H264/X264, the user's codec) cannot be written
by OpenCV's wheel (no H.264 encoder): where it cannot, PyAV's libx264 (the ``test`` extra,
``tests/h264_video.py``) writes the same frames, with the FourCC in an MP4 (avc1, libx264's
defaults: B-frames, so decoding order differs from display order), MKV and AVI (H264, X264);
PyAV is in the test extra, so these run everywhere the tests are installed as documented."""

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


@pytest.mark.parametrize("fourcc,ext,crf", [("avc1", "mp4", None), ("H264", "mkv", 30), ("X264", "avi", 18)])
def test_h264_reads_back(tmp_path: Path, fourcc: str, ext: str, crf: int | None) -> None:
    p = tmp_path / f"v.{ext}"
    if not _write(p, fourcc):
        # OpenCV's wheel has no H.264 encoder: PyAV's libx264 writes the same frames
        from h264_video import write_h264

        write_h264(p, _frames(), 30.0, crf=crf, codec_tag=None if ext == "mp4" else fourcc)
    _check_read_back(p)
