"""Side-by-side evaluation of independent items (queries of ``trajsig classify``) on threads."""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def usable_cores() -> int:
    """Cores this process may run on (``sched_getaffinity``, else ``cpu_count``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def parallel_map(fn: Callable[[T], R], items: Sequence[T], workers: int | None = None
                 ) -> Iterator[tuple[R | None, ValueError | None]]:
    """``(fn(item), None)`` or ``(None, the ValueError it raised)`` per item, in order, computed
    by ``workers`` threads (default: one per usable core).

    Threads pay off when ``fn`` spends its time in code that releases the GIL: the DTW search
    kernels are compiled with numba ``nogil=True``. The results are those of the plain loop.
    """

    def one(item: T) -> tuple[R | None, ValueError | None]:
        try:
            return fn(item), None
        except ValueError as ex:
            return None, ex

    n = usable_cores() if workers is None else int(workers)
    if n <= 1 or len(items) < 2:
        yield from map(one, items)
        return
    with concurrent.futures.ThreadPoolExecutor(max_workers=n) as pool:
        yield from pool.map(one, items)
