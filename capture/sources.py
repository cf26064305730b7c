"""Frame sources: a video file, an image folder/glob, a synthetic scene; and stereo pairing.

Every source streams: one frame is decoded at a time, nothing is buffered per video, so memory
does not depend on the length of the recording. A frame that cannot be decoded mid-stream is
yielded as ``None`` (with a :class:`CaptureWarning`), so the tracker marks it lost and goes on.

A :class:`StereoSource` pairs two sources. By default (``sync="strict"``) streams with different
frame counts or rates are refused; ``sync="truncate"`` pairs frame k with frame k and stops at the
shorter stream; ``sync="timestamps"`` pairs each left frame with the right frame nearest in time
(within half a right frame period, otherwise the right frame is missing, i.e. ``None``).
"""

from __future__ import annotations

import os
import queue
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
from trajsig.calibration.image_io import VideoSpec, expand_source, to_uint8
from trajsig.capture.errors import CaptureError
from trajsig.capture.frame_store import FrameStore

SYNC_POLICIES = ("strict", "truncate", "timestamps")


class CaptureWarning(UserWarning):
    """A recoverable problem in a stream (an unreadable frame)."""


@dataclass(frozen=True, eq=False)
class StereoFrame:
    """A synchronised stereo pair.

    Attributes:
        index: frame index (of the left stream); t: time in seconds.
        left, right: (H, W, 3) uint8 BGR or (H, W) uint8 grey images; ``None`` if unreadable.
    """

    index: int
    t: float
    left: np.ndarray | None
    right: np.ndarray | None


class FrameSource(Protocol):
    """A stream of frames of one camera."""

    name: str
    fps: float
    n_frames: int | None
    size: tuple[int, int] | None

    def __iter__(self) -> Iterator[tuple[int, float, np.ndarray | None]]: ...


_END = object()


class _Failed:
    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


def prefetched(items: Iterator, depth: int) -> Iterator:
    """Iterate ``items`` in a background thread, at most ``depth`` items ahead (bounded memory).

    OpenCV releases the GIL while decoding, so two prefetched streams decode in parallel with
    each other and with the tracking. Exceptions are re-raised in the consumer; closing the
    consumer stops the thread.
    """
    if depth <= 0:
        yield from items
        return
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: object) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put(item):
                    return
            put(_END)
        except BaseException as e:
            put(_Failed(e))

    th = threading.Thread(target=work, name="frame-prefetch", daemon=True)
    th.start()
    try:
        while True:
            item = q.get()
            if item is _END:
                return
            if isinstance(item, _Failed):
                raise item.exc
            yield item
    finally:
        stop.set()
        th.join(timeout=5.0)


def looks_grey(img: np.ndarray) -> bool:
    """True for a 2-D frame, or a 3-channel frame whose channels (nearly) agree (a monochrome
    camera stored as BGR, also after JPEG/MPEG compression)."""
    if img.ndim == 2:
        return True
    s = img[::16, ::16].astype(np.int16)
    return bool(np.percentile(np.abs(s[..., 0] - s[..., 1]) + np.abs(s[..., 1] - s[..., 2]), 99) <= 6)


def _normalise(img: np.ndarray) -> np.ndarray:
    """uint8 (H, W) grey or (H, W, 3) BGR from any decoded image."""
    img = to_uint8(img)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.ndim == 3 and img.shape[2] == 1:
        return img[..., 0]
    return img


#: FFmpeg's decoding threads per stream (``CAP_PROP_N_THREADS``; OpenCV's default is 2 for H.264,
#: 1 for MJPG). The two views already decode in threads of their own beside the tracking, and on
#: the long scene's x264 copies 1 thread took 8-12 % less CPU than 2 for the same frames (the
#: decoder's output does not depend on its thread count).
DECODER_THREADS = 1


def open_video(path: str) -> cv2.VideoCapture:
    """``path`` opened by OpenCV's FFmpeg reader with :data:`DECODER_THREADS` decoding threads (any
    other backend that opens it when FFmpeg cannot)."""
    cap = cv2.VideoCapture(path, cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, DECODER_THREADS])
    if not cap.isOpened():
        cap.release()
        cap = cv2.VideoCapture(path)
    return cap


class VideoFileSource:
    """Frames of a video file (any format OpenCV's FFmpeg backend reads), decoded one at a time.

    ``keep`` (``(budget bytes, pinned frame indices)``, set for the length of a run by
    :func:`capture.background_frames.decoded_once`): the next iteration decodes the whole stream
    ahead in a :class:`capture.frame_store.FrameStore` (``store``) instead of at most ``prefetch``
    frames ahead.
    """

    def __init__(self, spec: VideoSpec, fps: float | None = None, max_bad: int = 25,
                 prefetch: int = 4) -> None:
        self.spec = spec
        self.prefetch = prefetch
        self.name = str(spec.path)
        self.fps = float(fps or spec.fps or 25.0)
        self.n_frames = spec.n_frames or None
        self.size = spec.size
        self.max_bad = max_bad
        self.keep: tuple[int, frozenset[int]] | None = None
        self.store: FrameStore | None = None

    def __iter__(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        if self.keep is not None:
            self.store = FrameStore(self._frames(), *self.keep)
            return self.store.stream()
        return prefetched(self._frames(), self.prefetch)

    def _frames(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        cap = open_video(str(self.spec.path))
        if not cap.isOpened():
            raise CaptureError(f"{self.spec.path}: cannot open as a video")
        try:
            idx, bad = 0, 0
            grey: bool | None = None
            while True:
                ok, frame = cap.read()
                if ok and frame is not None:
                    frame = _normalise(frame)
                    if grey is None:
                        grey = looks_grey(frame)
                    if grey and frame.ndim == 3:
                        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
                    for j in range(bad):   # frames that failed to decode before this one
                        yield idx - bad + j, (idx - bad + j) / self.fps, None
                    bad = 0
                    yield idx, idx / self.fps, frame
                    idx += 1
                    continue
                # A failed read: the end, or a corrupt frame if the container says there is more.
                if self.n_frames is None or idx >= self.n_frames or bad >= self.max_bad:
                    break
                warnings.warn(CaptureWarning(f"{self.spec.path}: frame {idx} cannot be decoded; marked lost"),
                              stacklevel=2)
                bad += 1
                idx += 1
        finally:
            cap.release()


class ImageFolderSource:
    """Frames from a sorted list of image files; an unreadable image is yielded as ``None``."""

    def __init__(self, files: list[Path], fps: float | None = None, name: str = "",
                 prefetch: int = 4) -> None:
        self.prefetch = prefetch
        if not files:
            raise CaptureError(f"{name or 'image source'}: no image files")
        self.files = list(files)
        self.name = name or str(files[0].parent)
        self.fps = float(fps or 25.0)
        self.n_frames = len(self.files)
        first = None
        for f in self.files[:5]:
            first = cv2.imread(os.fspath(f), cv2.IMREAD_UNCHANGED)
            if first is not None:
                break
        if first is None:
            raise CaptureError(f"{self.name}: the first images cannot be read")
        self.size = (int(first.shape[1]), int(first.shape[0]))

    def __iter__(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        return prefetched(self._frames(), self.prefetch)

    def _frames(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        for i, f in enumerate(self.files):
            img = cv2.imread(os.fspath(f), cv2.IMREAD_UNCHANGED)
            if img is None or (img.shape[1], img.shape[0]) != self.size:
                why = "cannot be read" if img is None else f"has size {img.shape[1]}x{img.shape[0]}"
                warnings.warn(CaptureWarning(f"{f}: image {why}; frame {i} marked lost"), stacklevel=2)
                yield i, i / self.fps, None
                continue
            yield i, i / self.fps, _normalise(img)


class SceneViewSource:
    """One view of a synthetic :class:`capture.hand_scene.HandScene` (renders lazily)."""

    def __init__(self, scene: object, view: int) -> None:
        self.scene = scene
        self.view = view
        cfg = scene.config  # type: ignore[attr-defined]
        self.name = f"synthetic-{'left' if view == 0 else 'right'}"
        self.fps = float(cfg.fps)
        self.n_frames = int(cfg.n_frames)
        self.size = scene.cameras[view].image_size  # type: ignore[attr-defined]

    def __iter__(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        for k in range(self.n_frames):
            yield k, k / self.fps, self.scene.render(k)[self.view]  # type: ignore[attr-defined]


def open_source(src: str | os.PathLike[str], fps: float | None = None) -> FrameSource:
    """A frame source for a video file, an image folder or a glob (``calibration.image_io``)."""
    resolved = expand_source(src)
    if isinstance(resolved, VideoSpec):
        return VideoFileSource(resolved, fps)
    return ImageFolderSource(resolved, fps, name=os.fspath(src))


class StereoSource:
    """Synchronised pairs from two frame sources under a sync policy (see module docstring)."""

    def __init__(self, left: FrameSource, right: FrameSource, sync: str = "strict") -> None:
        if sync not in SYNC_POLICIES:
            raise CaptureError(f"unknown sync policy {sync!r} (choose {', '.join(SYNC_POLICIES)})")
        self.left, self.right, self.sync = left, right, sync
        if sync == "strict":
            if left.n_frames and right.n_frames and left.n_frames != right.n_frames:
                raise CaptureError(
                    f"left stream {left.name} has {left.n_frames} frames, right stream {right.name} has "
                    f"{right.n_frames}; pass --sync truncate or --sync timestamps to pair them anyway")
            if abs(left.fps - right.fps) > 1e-3 * max(left.fps, right.fps):
                raise CaptureError(
                    f"left stream runs at {left.fps:g} fps, right at {right.fps:g} fps; pass --sync "
                    "timestamps to pair frames by time")

    @property
    def n_frames(self) -> int | None:
        """Number of pairs (None when unknown)."""
        a, b = self.left.n_frames, self.right.n_frames
        if self.sync == "timestamps":
            return a
        if a is None or b is None:
            return a if b is None else b if a is None else None
        return min(a, b)

    @property
    def fps(self) -> float:
        return self.left.fps

    def __iter__(self) -> Iterator[StereoFrame]:
        if self.sync == "timestamps":
            yield from self._by_time()
            return
        it_r = iter(self.right)
        for il, tl, imgl in self.left:
            try:
                _, _, imgr = next(it_r)
            except StopIteration:
                if self.sync == "strict":
                    raise CaptureError(f"right stream {self.right.name} ended at frame {il} before the left "
                                       "one; pass --sync truncate to stop at the shorter stream") from None
                return
            yield StereoFrame(il, tl, imgl, imgr)
        if self.sync == "strict":
            for ir, _, _ in it_r:
                raise CaptureError(f"left stream {self.left.name} ended at frame {ir} before the right one; "
                                   "pass --sync truncate to stop at the shorter stream")

    def _by_time(self) -> Iterator[StereoFrame]:
        half = 0.5 / self.right.fps
        it_r = iter(self.right)
        cur = next(it_r, None)
        nxt = next(it_r, None)
        for il, tl, imgl in self.left:
            # advance while the next right frame is at least as close to tl
            while nxt is not None and abs(nxt[1] - tl) <= abs(cur[1] - tl):
                cur, nxt = nxt, next(it_r, None)
            imgr = cur[2] if cur is not None and abs(cur[1] - tl) <= half + 1e-9 else None
            yield StereoFrame(il, tl, imgl, imgr)


def scene_stereo_source(scene: object) -> StereoSource:
    """A :class:`StereoSource` over both views of a synthetic hand scene (each pair rendered once)."""
    return StereoSource(SceneViewSource(scene, 0), SceneViewSource(scene, 1))
