"""Per-thread work arrays reused across describe() calls (issue 16: page faults).

A temporary of a few hundred kB to a few MB allocated afresh in every call is, under glibc's
allocator, often handed back to the system at the call's end and faulted in again at the next
(a minor page fault per 4 kB page: ~490 per 200-sample describe() on numpy, ~1.2 ms of system
time at this machine's ~2.5 µs per fault). The window choice's largest temporaries live in
these arrays instead: one flat float64 array per name and thread, grown when a call needs more
and otherwise kept. An array is valid until the same thread asks for the same name again, so a
name belongs to one stage of one call (and never to a value that the call returns).
"""

from __future__ import annotations

import math
import threading

import numpy as np

_local = threading.local()


def work_array(name: str, shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialised C-contiguous float64 array of ``shape``, this thread's array ``name``
    (grown only)."""
    arrays = getattr(_local, "arrays", None)
    if arrays is None:
        arrays = _local.arrays = {}
    size = math.prod(shape)
    buf = arrays.get(name)
    if buf is None or buf.size < size:
        buf = arrays[name] = np.empty(max(size, 1))
    return buf[:size].reshape(shape)
