"""Whether describe()'s short-curve stages run numpy or their compiled kernels (the measured edge
table, :mod:`.window_edge_kernel`): a ski-rental rule, as :mod:`~trajsig.signature.matching.dtw_engine`'s.

A compiled kernel costs a one-off price per process: numba's import (unless something else
already imported it) plus loading the kernel from numba's on-disk cache, or compiling it when the
cache has none. One `trajsig describe` of a short trajectory would never earn that back; `learn`
and `classify`, which describe thousands of short signs in one process, do. So a process runs
numpy and adds up what the compiled kernel would have saved (the numpy wall time of each call
times :data:`SAVED_FRACTION`); once that total plus the next call's saving reaches the price it
switches for good (total time at most about twice that of the better choice in hindsight). A
process where the kernel is already compiled uses it directly.

``TRAJSIG_SHORT_KERNEL=numpy`` or ``=compiled`` in the environment (or :func:`set_mode`, or
:func:`using`) fixes the choice; the default is ``auto``.
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import AbstractContextManager

from trajsig.signature.lazy_jit import LazyKernel, checked_mode, fixed_mode, rental_choice

NUMBA_IMPORT_S = 1.0
"""Wall s of numba's import in a process that has not imported it (bench/results/short_kernel.md)."""
KERNEL_LOAD_S = 1.4
"""Wall s to load the edge-table kernels from a warm numba cache, numba already imported (its
first cached load in a process starts numba's code generator; bench/results/short_kernel.md)."""
KERNEL_COMPILE_S = 9.0
"""Wall s to compile the edge-table kernels from an empty cache (bench/results/short_kernel.md)."""
SAVED_FRACTION = 0.35
"""Share of a numpy edge-table call's time that the compiled kernel saves (measured in one
process, calls alternating: 0.3–0.55 at 30–1000 samples; bench/results/short_kernel.md)."""

_lock = threading.Lock()
_state = {"mode": os.environ.get("TRAJSIG_SHORT_KERNEL", "auto"), "saved": 0.0, "last": 0.0,
          "price": None}


def set_mode(mode: str) -> None:
    """Fix the implementation: ``"auto"`` (the rule above), ``"numpy"`` or ``"compiled"``."""
    _state["mode"] = checked_mode(mode)


def using(mode: str) -> AbstractContextManager[None]:
    """``with using("numpy"):`` runs a block under a fixed mode (:func:`set_mode`), then restores
    the previous one."""
    return fixed_mode(_state, mode)


def price_seconds(kernels: tuple[LazyKernel, ...]) -> float:
    """Predicted wall s to get ``kernels`` compiled in this process: numba's import unless it is
    imported, plus their cached load or (no cache index found) their compilation."""
    importing = 0.0 if "numba" in sys.modules else NUMBA_IMPORT_S
    cached = all(k.cache_index_exists() for k in kernels)
    return importing + (KERNEL_LOAD_S if cached else KERNEL_COMPILE_S)


def use_compiled(kernels: tuple[LazyKernel, ...]) -> bool:
    """Whether the next call should run the compiled ``kernels`` (see the module docstring); the
    next call's saving is predicted as the last numpy call's."""
    return rental_choice(_state, _lock, kernels, lambda: price_seconds(kernels),
                         lambda: _state["saved"] + _state["last"])


def charge(seconds: float) -> None:
    """Book a numpy call of ``seconds`` wall: the compiled kernel would have saved
    :data:`SAVED_FRACTION` of it."""
    with _lock:
        _state["last"] = SAVED_FRACTION * seconds
        _state["saved"] += _state["last"]


def reset() -> None:
    """Forget the process' booked savings and price (tests)."""
    with _lock:
        _state.update(saved=0.0, last=0.0, price=None)
