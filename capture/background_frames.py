"""Frames spread over a whole recording, to learn a static camera's background from.

A background learnt from the first second or so of a recording contains a hand that rests or
moves slowly there (a real hand pauses, rests on the desk, enters late). The per-pixel median of
frames spread over the *whole* recording excludes a hand that moves at all over it: a pixel shows
the hand in less than half of such frames unless the hand covers it for most of the recording.

For recorded files (a video file, an image folder, a synthetic scene) :func:`spread_frames`
reads ``k`` frames evenly spaced over the recording by random access (a video is opened a second
time and sought; the tracking pass itself still streams). A live or unknown-length stream has no
such frames (None): the caller uses the pairs it has buffered. Memory: ``k`` frames per view,
whatever the recording's length.

That random access decodes each video a second time (an H.264 video is read through). Within
:func:`decoded_once` (a tracking run that learns such a background) a video source instead
decodes its stream once, ahead of the tracking, into a :class:`capture.frame_store.FrameStore`,
and :func:`spread_frames` takes the frames from there; memory then holds up to the whole decoded
recording (at most the budget), and a recording larger than the budget is streamed and read
twice as before.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import cv2
import numpy as np
from trajsig.capture.sources import (
    ImageFolderSource,
    SceneViewSource,
    VideoFileSource,
    _normalise,
    looks_grey,
    open_video,
)

#: Frames per view spread over a recording (odd: the median is one of them).
SPREAD_FRAMES = 15


def spread_indices(n_frames: int, k: int = SPREAD_FRAMES) -> np.ndarray:
    """(m,) sorted distinct frame indices, m = min(k, n_frames), evenly spread over 0..n_frames-1."""
    if n_frames <= 0:
        return np.zeros(0, np.intp)
    return np.unique(np.round(np.linspace(0, n_frames - 1, min(k, n_frames))).astype(np.intp))


def spread_frames(source: object, n_frames: int | None, k: int = SPREAD_FRAMES,
                  have: dict[int, np.ndarray] | None = None) -> list[np.ndarray] | None:
    """``k`` frames of one view's ``source`` evenly spread over its ``n_frames`` (:func:`spread_indices`).

    Parameters
    ----------
    source : FrameSource
        A :class:`capture.sources.VideoFileSource`, :class:`~capture.sources.ImageFolderSource`
        or :class:`~capture.sources.SceneViewSource`; any other (live) source gives None.
    n_frames : int or None
        Frames of the recording (the stereo source's pair count); None (unknown) gives None.
    k : int
        Frames wanted.
    have : dict, optional
        Frames already decoded (frame index -> frame, e.g. the pairs buffered at the start): not
        read again.

    Returns
    -------
    list of ndarray or None
        The readable frames ((H, W) grey or (H, W, 3) BGR uint8, as the source yields them), or
        None when the source has no random access or fewer than 3 frames could be read.
    """
    if not n_frames or n_frames < 3:
        return None
    all_idx = spread_indices(int(n_frames), k)
    have = {int(i): f for i, f in (have or {}).items() if f is not None}
    idx = np.array([i for i in all_idx if int(i) not in have], np.intp)
    out: list[np.ndarray] = []
    if idx.size == 0:
        pass
    elif isinstance(source, SceneViewSource):
        out = [source.scene.render(int(i))[source.view] for i in idx]  # type: ignore[attr-defined]
    elif isinstance(source, ImageFolderSource):
        for i in idx:
            if i < len(source.files):
                img = cv2.imread(os.fspath(source.files[i]), cv2.IMREAD_UNCHANGED)
                if img is not None and (img.shape[1], img.shape[0]) == source.size:
                    out.append(_normalise(img))
    elif isinstance(source, VideoFileSource):
        got = source.store.frames(idx) if source.store is not None else None
        if got is None:
            got = _video_frames(str(source.spec.path), idx)
        out = [f for f in got if f is not None]
    else:
        return None
    out = [have[int(i)] for i in all_idx if int(i) in have] + out
    if have:
        # the layout the tracker sees: a video source decides grey or colour from its frame 0,
        # this module's reader from the first frame it reads itself (a colour object in frame 0
        # of a grey-looking scene, or none, would otherwise mix the two)
        grey = next(iter(have.values())).ndim == 2
        out = [_as_layout(f, grey) for f in out]
    return out if len(out) >= 3 else None


def _as_layout(frame: np.ndarray, grey: bool) -> np.ndarray:
    """``frame`` as (H, W) grey when ``grey``, else as (H, W, 3) BGR (a grey frame replicated)."""
    if grey and frame.ndim == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if not grey and frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    return frame


def spread_pair(source: object, k: int = SPREAD_FRAMES, have: Sequence[object] = ()
                ) -> tuple[list[np.ndarray], list[np.ndarray]] | None:
    """Both views' :func:`spread_frames` of a stereo ``source`` (its ``left``, ``right`` and
    ``n_frames``), or None when either view has none (a synthetic scene is rendered once per
    frame for both views). ``have``: pairs already decoded (:class:`capture.sources.StereoFrame`,
    e.g. the buffered ones), not read again."""
    hl = {fr.index: fr.left for fr in have}  # type: ignore[attr-defined]
    hr = {fr.index: fr.right for fr in have}  # type: ignore[attr-defined]
    left, right = getattr(source, "left", None), getattr(source, "right", None)
    n = getattr(source, "n_frames", None)
    if isinstance(left, SceneViewSource) and isinstance(right, SceneViewSource) and left.scene is right.scene:
        if not n or n < 3:
            return None
        idx = spread_indices(int(n), k)
        pairs = [(hl[i], hr[i]) if hl.get(i) is not None and hr.get(i) is not None
                 else left.scene.render(int(i)) for i in idx]  # type: ignore[attr-defined]
        return [p[left.view] for p in pairs], [p[right.view] for p in pairs]
    # one view after the other: two H.264 decoders at once took up to 2 x the CPU (their own
    # frame threads), for no wall-clock gain on a loaded machine
    a = spread_frames(left, n, k, hl)
    b = spread_frames(right, n, k, hr) if a is not None else None
    return None if a is None or b is None else (a, b)


#: Bytes of decoded frames kept per view by :func:`decoded_once` (1 GiB: 690 720x720 colour frames,
#: 23 s at 30 fps; the user's 378-pair recording takes 588 MB per view).
KEEP_BYTES = 1 << 30


def memory_cap() -> int:
    """A quarter of the memory available now (bytes; psutil's ``virtual_memory().available``),
    the most :func:`decoded_once` keeps per view; no cap where psutil cannot tell."""
    try:
        import psutil

        return int(psutil.virtual_memory().available) // 4
    except (ImportError, OSError, AttributeError):
        return 1 << 62


@contextmanager
def decoded_once(source: object, budget: int = KEEP_BYTES) -> Iterator[None]:
    """Within the block, each :class:`~capture.sources.VideoFileSource` view of the stereo
    ``source`` whose whole recording fits in ``budget`` bytes (per view) decodes its stream once into a
    :class:`~capture.frame_store.FrameStore` when it is next iterated, and :func:`spread_frames`
    takes its frames from there (the same frames: the store holds what the stream yields).

    Views already kept by an enclosing block are left to it; ``budget`` <= 0 keeps nothing.
    ``budget`` is capped at a quarter of the memory available now (:func:`memory_cap`), so the two
    views keep at most half of it: on a small machine, or beside other work (``trajsig batch``
    workers), a recording that does not fit is read twice instead (the same trajectory).
    """
    budget = min(int(budget), memory_cap())
    n = getattr(source, "n_frames", None)
    mine = []
    if n and n >= 3 and budget > 0:
        pinned = frozenset(int(i) for i in spread_indices(int(n)))
        for v in (getattr(source, "left", None), getattr(source, "right", None)):
            if isinstance(v, VideoFileSource) and v.keep is None and v.size is not None \
                    and int(n) * v.size[0] * v.size[1] * 3 <= budget:
                v.keep, v.store = (int(budget), pinned), None
                mine.append(v)
    try:
        yield
    finally:
        for v in mine:
            if v.store is not None:
                v.store.close()
            v.keep = v.store = None


#: Frames before its target that a seek of OpenCV's FFmpeg reader lands on and decodes forward from
#: (its ``seek`` steps back by 16 frames first): a nearer target is reached by grabbing.
SEEK_BACK = 16
#: Codecs (FOURCC) whose every frame is a keyframe: only these are sought. Any other (H.264, HEVC,
#: MPEG-4...) is read through by grabbing: a seek there decodes from the keyframe before it (up to
#: 250 frames back in x264's default), and grabbing gave the same frames for 7-14 % less CPU on the
#: long scene's x264 copies (session 12).
INTRA_ONLY = frozenset({"MJPG", "MJPA", "MJPB", "JPEG", "AVRN", "DMB1"})


def _intra_only(cap: cv2.VideoCapture) -> bool:
    """Whether the opened video's codec codes every frame on its own (:data:`INTRA_ONLY`)."""
    code = int(cap.get(cv2.CAP_PROP_FOURCC))
    return "".join(chr((code >> (8 * k)) & 0xFF) for k in range(4)).upper() in INTRA_ONLY


def _video_frames(path: str, idx: np.ndarray, seek: bool = True) -> list[np.ndarray]:
    """Frames ``idx`` (sorted) of a video (a frame that fails is skipped); grey when the first one
    looks grey (as :class:`capture.sources.VideoFileSource` yields them).

    A target is reached by a seek or by grabbing (decoding without conversion) the frames before
    it, whichever costs less: a seek decodes from a keyframe at least :data:`SEEK_BACK` frames
    before its target (cheap in an intra-only video such as MJPG, up to a group of pictures in
    H.264: 250 frames by x264's default). The first target more than :data:`SEEK_BACK` frames on
    is sought, the next one grabbed (both costs timed, wall clock); then a seek is made only while
    the last one took less than grabbing the gap would. The cost is so at most about one
    sequential decode of the video plus one seek. ``seek=False``, or a codec that is not
    intra-only (:data:`INTRA_ONLY`): grabbing only.
    """
    cap = open_video(path)
    out: list[np.ndarray] = []
    grey: bool | None = None

    def keep(frame: np.ndarray | None) -> None:
        nonlocal grey
        if frame is None:
            return
        frame = _normalise(frame)
        if grey is None:
            grey = looks_grey(frame)
        if grey and frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        out.append(frame)

    try:
        if not cap.isOpened():
            return out
        seek = seek and _intra_only(cap)
        pos = 0                                # index of the frame the next grab gives
        per_frame = seek_cost = None           # wall s of one grab / of one seek and read
        n_grab, t_grab = 0, 0.0
        for i in (int(v) for v in idx):
            gap = i - pos
            if seek_cost is None:              # no seek timed yet: a far target is sought
                by_seek = seek and gap > SEEK_BACK
            elif per_frame is None:            # no grab timed yet: grab, to compare
                by_seek = False
            else:
                by_seek = seek and seek_cost < gap * per_frame
            if by_seek:
                t0 = time.perf_counter()
                if cap.set(cv2.CAP_PROP_POS_FRAMES, float(i)):
                    ok, frame = cap.read()
                    if ok:
                        keep(frame)
                    pos = i + 1
                    seek_cost = time.perf_counter() - t0
                    continue
                seek = False
            t0 = time.perf_counter()
            while pos < i:
                if not cap.grab():
                    return out
                pos += 1
            ok = cap.grab()
            pos += 1
            n_grab, t_grab = n_grab + gap + 1, t_grab + time.perf_counter() - t0
            per_frame = t_grab / n_grab
            if ok:
                keep(cap.retrieve()[1])
    finally:
        cap.release()
    return out
