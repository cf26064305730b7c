"""One view's frames decoded once, ahead of the tracking, in a thread of their own, and kept.

The foreground tracker learns its background from frames spread over the *whole* recording
(:mod:`capture.background_frames`) before it tracks the first pair. Read from the file, that is a
second decoding of each video (an H.264 video is read through: its frames depend on each other),
about as costly as the tracking pass's own decoding. A :class:`FrameStore` instead decodes the
stream once, as fast as it goes, in its own thread, and keeps the frames: the tracking pass
takes them from memory (:meth:`FrameStore.stream`, each frame dropped once it has been handed
over, except the ``pinned`` ones), and the background frames are taken from the same store
(:meth:`FrameStore.frames`) once the decoding has reached them.

Memory: the decoding runs ahead of the tracking, so the store holds up to the whole recording
(width x height x 3 bytes per colour frame: 1.55 MB for 720x720, 588 MB per view for 378
frames). It never holds more than ``budget`` bytes of frames not yet handed over (plus the
``pinned`` frames kept after they were): at the budget the decoding waits for the tracking to take
frames, and :meth:`FrameStore.frames` answers None for frames it cannot reach
(the caller then reads them from the file, as before).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np


class FrameStore:
    """The items ``(index, t, frame or None)`` of ``items``, decoded in a daemon thread.

    Parameters
    ----------
    items : iterable of (int, float, ndarray or None)
        The view's frames in order (:meth:`capture.sources.VideoFileSource._frames`); its
        exceptions are raised in the consumer at the point where they happened.
    budget : int
        Bytes of frames decoded and not yet handed over, at most (the decoding waits at it).
        Frames handed over are not counted, pinned ones included: the ``pinned`` frames the
        store keeps after handing them over come on top (15 frames per view for the background).
    pinned : iterable of int
        Frame indices kept after :meth:`stream` has handed them over, for :meth:`frames`.
    """

    def __init__(self, items: Iterable[tuple[int, float, np.ndarray | None]], budget: int,
                 pinned: Iterable[int] = ()) -> None:
        self.budget = int(budget)
        self.pinned = {int(i) for i in pinned}
        self._cv = threading.Condition()
        self._items: list[Any] = []          # None once handed over (and not pinned)
        self._held = 0                       # bytes of frames held and not yet handed over
        self._done = False
        self._full = False                   # the decoding waits at the budget
        self._stop = False
        self._error: BaseException | None = None
        self._last = -1                      # index of the last frame decoded
        self._thread = threading.Thread(target=self._decode, args=(iter(items),), name="frame-store",
                                        daemon=True)
        self._thread.start()

    def _decode(self, items: Iterator[tuple[int, float, np.ndarray | None]]) -> None:
        try:
            for item in items:
                size = item[2].nbytes if item[2] is not None else 0
                with self._cv:
                    self._full = self._held + size > self.budget and self._held > 0
                    self._cv.notify_all()
                    self._cv.wait_for(lambda s=size: self._stop or self._held + s <= self.budget
                                      or self._held == 0)
                    self._full = False
                    if self._stop:
                        return
                    self._items.append(item)
                    self._held += size
                    self._last = int(item[0])
                    self._cv.notify_all()
        except BaseException as e:        # handed to the consumer
            with self._cv:
                self._error = e
        finally:
            with self._cv:
                self._done = True
                self._cv.notify_all()

    def stream(self) -> Iterator[tuple[int, float, np.ndarray | None]]:
        """The items in order, as they are decoded; closing it stops the decoding."""
        k = 0
        try:
            while True:
                with self._cv:
                    self._cv.wait_for(lambda k=k: k < len(self._items) or self._done)
                    if k >= len(self._items):
                        if self._error is not None:
                            raise self._error
                        return
                    item = self._items[k]
                    if item[2] is not None:
                        self._held -= item[2].nbytes
                    if item[0] not in self.pinned:
                        self._items[k] = None
                    self._cv.notify_all()
                k += 1
                yield item
        finally:
            self.close()

    def frames(self, idx: Iterable[int]) -> list[np.ndarray | None] | None:
        """The frames ``idx`` (pinned indices), waiting for the decoding to reach them.

        Returns
        -------
        list of (ndarray or None) or None
            One entry per index (None: not in the stream or unreadable); None when the store
            cannot give them: an index not pinned, the decoding stopped by an error or waiting at
            the budget before reaching them.
        """
        want = [int(i) for i in idx]
        if any(i not in self.pinned for i in want):
            return None
        last = max(want, default=-1)
        with self._cv:
            self._cv.wait_for(lambda: self._done or self._full or self._reached(last))
            if self._error is not None or not (self._done or self._reached(last)):
                return None
            by_index = {it[0]: it[2] for it in self._items if it is not None}
        return [by_index.get(i) for i in want]

    def _reached(self, index: int) -> bool:
        return self._last >= index

    def close(self) -> None:
        """Stop the decoding (the frames held are released with the store)."""
        with self._cv:
            self._stop = True
            self._cv.notify_all()
