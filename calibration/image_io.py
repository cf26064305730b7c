"""Image sources: a folder of images (sorted by name), a glob pattern, or a video file.

``expand_source`` resolves the source; ``iter_grey_frames`` yields grey frames from it (every
k-th frame of a video). Problems raise :class:`SourceError` (a ``ValueError``) naming the source.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

IMAGE_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pbm",
                              ".webp", ".jp2", ".exr", ".hdr", ".sr", ".ras", ".pnm"})
VIDEO_EXTENSIONS = frozenset({".avi", ".mp4", ".mov", ".mkv", ".mpg", ".mpeg", ".m4v", ".wmv", ".webm",
                              ".ogv", ".flv", ".mjpeg", ".mjpg", ".3gp", ".ts"})


class SourceError(ValueError):
    """An image or video source that cannot be resolved or read."""


@dataclass(frozen=True)
class VideoSpec:
    """A video file source.

    Attributes:
        path: the file. n_frames: frame count reported by the container (may be 0 if unknown).
        fps: frames per second reported (0.0 if unknown). size: (width, height).
    """

    path: Path
    n_frames: int
    fps: float
    size: tuple[int, int]


def natural_key(p: Path) -> tuple:
    """Sort key: by name with digit runs compared as numbers (img2 < img10), then full path."""
    parts = re.split(r"(\d+)", p.name)
    return (tuple((0, int(t)) if t.isdigit() else (1, t.lower()) for t in parts), str(p))


def _is_image(p: Path) -> bool:
    return p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS


def _is_text(path: Path, n: int = 4096) -> bool:
    """True if the file starts with UTF-8 text and no NUL byte (every video container has binary
    headers with NUL bytes in their first kilobytes)."""
    try:
        with Path(path).open("rb") as f:
            head = f.read(n)
    except OSError:
        return False
    if not head or b"\0" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start >= len(head) - 4  # only a character cut at the end of the block
    return True


def probe_video(path: Path) -> VideoSpec:
    """Open ``path`` as a video and read its properties; :class:`SourceError` if it cannot be read."""
    if _is_text(path):  # FFmpeg would open it as raw video of some made-up frame size
        raise SourceError(f"{path}: is not a video (it is a text file)")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise SourceError(f"{path}: cannot open as a video")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        ok, frame = cap.read()
        if not ok or frame is None:
            raise SourceError(f"{path}: video has no readable frame")
        return VideoSpec(path=path, n_frames=max(n, 0), fps=fps if np.isfinite(fps) else 0.0,
                         size=(int(frame.shape[1]), int(frame.shape[0])))
    finally:
        cap.release()


def expand_source(src: str | os.PathLike[str]) -> list[Path] | VideoSpec:
    """Resolve an image source.

    Args:
        src: a folder (its image files, natural-sorted by name), a glob pattern (``"cam/*.png"``,
            natural-sorted), a single image file (a one-element list), or a video file.

    Returns:
        a list of image paths, or a :class:`VideoSpec`.
    """
    text = os.fspath(src)
    p = Path(text)
    if p.is_dir():
        files = sorted((f for f in p.iterdir() if _is_image(f)), key=natural_key)
        if not files:
            raise SourceError(f"{p}: folder contains no image files")
        return files
    if p.is_file():
        if p.suffix.lower() in IMAGE_EXTENSIONS:
            return [p]
        return probe_video(p)
    if glob.has_magic(text):
        files = sorted((Path(f) for f in glob.glob(text) if _is_image(Path(f))), key=natural_key)
        if not files:
            raise SourceError(f"{text}: glob matches no image files")
        return files
    raise SourceError(f"{text}: no such file, folder or glob")


def read_grey(path: str | os.PathLike[str]) -> np.ndarray:
    """(H, W) uint8 grey image from a file (colour is converted, 16-bit scaled); SourceError if unreadable."""
    img = cv2.imread(os.fspath(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SourceError(f"{path}: unreadable image file")
    return to_grey(img)


def to_uint8(img: np.ndarray) -> np.ndarray:
    """The image in uint8 (uint16 scaled by 1/257, anything else clipped to 0..255 and rounded)."""
    if img.dtype == np.uint16:
        return (img / 257.0).round().astype(np.uint8)
    if img.dtype != np.uint8:
        return np.clip(np.asarray(img, dtype=np.float64), 0, 255).round().astype(np.uint8)
    return img


def to_grey(img: np.ndarray) -> np.ndarray:
    """(H, W) uint8 grey version of an (H, W[, 3|4]) image of dtype uint8/uint16/float."""
    img = to_uint8(img)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 1:
        return img[..., 0]
    return img


def iter_video_frames(spec: VideoSpec, step: int = 1, grey: bool = True) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``("frame{index:06d}", image)`` for every ``step``-th frame of a video (index 0, step, ...)."""
    if step < 1:
        raise SourceError(f"frame step must be >= 1, got {step}")
    cap = cv2.VideoCapture(str(spec.path))
    if not cap.isOpened():
        raise SourceError(f"{spec.path}: cannot open as a video")
    try:
        idx = 0
        while True:
            if idx % step == 0:
                ok, frame = cap.read()
                if not ok:
                    break
                yield f"{spec.path.name}#frame{idx:06d}", (to_grey(frame) if grey else frame)
            else:
                if not cap.grab():
                    break
            idx += 1
    finally:
        cap.release()


def iter_grey_frames(source: list[Path] | VideoSpec, step: int = 1) -> Iterator[tuple[str, np.ndarray]]:
    """Yield ``(name, (H, W) uint8 grey frame)`` from a resolved source; images: every file (``step``
    ignored); video: every ``step``-th frame."""
    if isinstance(source, VideoSpec):
        yield from iter_video_frames(source, step)
    else:
        for f in source:
            yield str(f), read_grey(f)


def source_length(source: list[Path] | VideoSpec, step: int = 1) -> int | None:
    """Number of frames :func:`iter_grey_frames` will yield (None when a video does not say)."""
    if isinstance(source, VideoSpec):
        return (source.n_frames + step - 1) // step if source.n_frames > 0 else None
    return len(source)
