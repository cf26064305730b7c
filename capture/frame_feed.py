"""Frames handed one at a time from the thread that reads them to a session running in its own.

A tracking session pulls its pairs from a source (``for fr in source``). To run two sessions side
by side over *one* reading of the streams, and to let one of them go on while the other is
stopped, each session gets a :class:`FedSource`: iterating it returns the pairs that the reading
thread :meth:`FrameFeed.give` s it, one at a time. The reader can wait until the session asks for
its next pair (:meth:`FrameFeed.wait_idle`), i.e. has dealt with every pair given so far, and read
the session's records safely then; :meth:`FrameFeed.stop` makes the session's next request raise
:class:`FeedStopped`, :meth:`FrameFeed.end` ends its stream.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from typing import Any

from trajsig.capture.sources import StereoFrame, StereoSource

_END = object()
_STOP = object()


class FeedStopped(Exception):
    """Raised in a fed session when the reader stops it (its trial lost)."""


class FrameFeed:
    """One-pair hand-over between a reading thread and a consuming thread."""

    def __init__(self) -> None:
        self._cv = threading.Condition()
        self._item: Any = None
        self._pending = False
        self._wants = False
        self.done = False

    def pairs(self) -> Iterator[StereoFrame]:
        """The consumer's side: the pairs given, until :meth:`end` (or :meth:`stop`: raises)."""
        while True:
            with self._cv:
                self._wants = True
                self._cv.notify_all()
                self._cv.wait_for(lambda: self._pending)
                item, self._pending, self._wants = self._item, False, False
            if item is _END:
                return
            if item is _STOP:
                raise FeedStopped
            yield item

    def _put(self, item: Any) -> None:
        with self._cv:
            self._cv.wait_for(self._idle)
            if not self.done:
                self._item, self._pending = item, True
                self._cv.notify_all()

    def give(self, fr: StereoFrame) -> None:
        """Hand ``fr`` over once the consumer asks for it (nothing when the consumer is done)."""
        self._put(fr)

    def end(self) -> None:
        """End the consumer's stream."""
        self._put(_END)

    def stop(self) -> None:
        """Make the consumer's next request raise :class:`FeedStopped`."""
        self._put(_STOP)

    def wait_idle(self) -> None:
        """Wait until the consumer asks for its next pair or has finished."""
        with self._cv:
            self._cv.wait_for(self._idle)

    def _idle(self) -> bool:
        return (self._wants and not self._pending) or self.done

    def finish(self) -> None:
        """Called by the consumer's thread when it returns or raises."""
        with self._cv:
            self.done = True
            self._cv.notify_all()


class FedSource:
    """A :class:`StereoSource` look-alike (names, rate, length of ``source``) whose pairs come
    from a :class:`FrameFeed`; iterable once."""

    def __init__(self, source: StereoSource, feed: FrameFeed) -> None:
        self.left, self.right = source.left, source.right
        self.fps, self.n_frames = source.fps, source.n_frames
        self.feed = feed

    def __iter__(self) -> Iterator[StereoFrame]:
        return self.feed.pairs()


class FedRun:
    """``work()`` (a session's ``run``, reading a :class:`FedSource` of ``feed``) in a daemon
    thread; its return value or exception kept for :meth:`join`."""

    def __init__(self, work: Callable[[], Any], feed: FrameFeed) -> None:
        self.feed = feed
        self.value: Any = None
        self.error: BaseException | None = None

        def target() -> None:
            try:
                self.value = work()
            except BaseException as e:    # handed to the reading thread
                self.error = e
            finally:
                feed.finish()

        self._thread = threading.Thread(target=target, daemon=True)
        self._thread.start()

    def join(self) -> None:
        """Wait for the thread to end."""
        self._thread.join()
