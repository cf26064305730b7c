"""OpenCV's own thread pool during a tracking run (``StereoTrackingConfig.opencv_threads``).

The trackers already spread their work over threads of their own (the foreground tracker's two
views, ``--segmentation auto``'s two trials, one decoding thread per stream), and almost every
OpenCV call they make is on a small image (a half-resolution frame, a window around the hand)
where OpenCV's pool spends more CPU on handing out and joining its pieces than it saves
(bench/results/tracking_arm_long.md). A run therefore sets the pool to ``n`` threads for its
duration (1 by default). FFmpeg's decoding threads do not depend on it.

``cv2.setNumThreads`` is process-wide, so concurrent runs share one setting: a reference count
under a lock. The first run to start saves the setting and sets its ``n``; a run that starts
while another holds the setting keeps that one (its own ``n`` is not applied: first wins); the
last run to end restores the saved setting, but only if the pool is still at the ``n`` that was
set (a change made meanwhile by someone else is left alone).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import cv2

_lock = threading.Lock()
_users = 0
_saved = 0
_set = 0


@contextmanager
def opencv_threads(n: int | None) -> Iterator[None]:
    """Run the ``with`` body with OpenCV's pool at ``n`` threads (None: as it is).

    Parameters
    ----------
    n : int or None
        Threads for OpenCV's parallel loops (1 = none besides the calling thread); ignored
        while another run holds the setting (see the module docstring).
    """
    global _users, _saved, _set
    if n is None:
        yield
        return
    with _lock:
        if _users == 0:
            _saved = cv2.getNumThreads()
            cv2.setNumThreads(n)
            _set = cv2.getNumThreads()
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0 and cv2.getNumThreads() == _set:
                cv2.setNumThreads(_saved)
