"""Writing H.264 test videos with PyAV's libx264 (the ``test`` extra, required: ``pip install -c
constraints.txt -e '.[test]'``; OpenCV's wheel has no H.264 encoder).

The user's recordings are H.264, whose inter-frame coding (skipped blocks, smoothed low-contrast
texture, a different quantiser per frame type) is what the MJPG and mp4v test videos lack. Tests
write their H.264 copies with :func:`write_h264` and read them back through the project's own
:func:`trajsig.capture.sources.open_source` (OpenCV's FFmpeg decodes H.264).

``tests/conftest.py`` puts this folder on ``sys.path``: ``from h264_video import write_h264``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import av
import numpy as np


def write_h264(path: Path, frames: Iterable[np.ndarray], fps: float = 30.0, crf: int | None = None,
               codec_tag: str | None = None) -> Path:
    """Encode BGR or grey uint8 frames as H.264 (libx264, yuv420p) into ``path``.

    Parameters
    ----------
    path : Path
        Output file; the container follows its suffix (``.mp4``, ``.mkv``, ``.avi``).
    frames : iterable of ndarray
        (H, W, 3) BGR or (H, W) grey uint8 frames, all of one even size.
    fps : float
        Frame rate (frames/s).
    crf : int, optional
        libx264's constant rate factor (0-51, lower is better; libx264's default 23 when None).
    codec_tag : str, optional
        FourCC written into the container (e.g. ``"H264"``, ``"X264"`` in AVI).

    Returns
    -------
    Path
        ``path``.
    """
    with av.open(str(path), "w") as out:
        stream = None
        for img in frames:
            if stream is None:
                h, w = img.shape[:2]
                stream = out.add_stream("libx264", rate=round(fps))
                stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
                if crf is not None:
                    stream.options = {"crf": str(crf)}
                if codec_tag is not None:
                    stream.codec_tag = codec_tag
            fmt = "gray" if img.ndim == 2 else "bgr24"
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format=fmt)):
                out.mux(packet)
        if stream is not None:
            for packet in stream.encode():
                out.mux(packet)
    return path
