"""Which implementation runs a :func:`~trajsig.signature.matching.dtw.dtw` call: the NumPy
wavefront (:mod:`~trajsig.signature.matching.dtw_wavefront`, nothing to compile) or the compiled
kernel (:mod:`~trajsig.signature.matching.dtw_kernels`). Both give the same bits.

Getting the compiled kernel costs a one-off price per process: loading it from numba's on-disk
cache (numba's import and start-up, about 1.5 s wall here) or, with an empty cache, compiling it
(about 12 s). Below that price the wavefront answers at once; the compiled kernel is several
times faster per call. The rule is the ski-rental one: a process runs the wavefront until the
wall time it has spent there plus the predicted time of the next call reaches the price of the
compiled kernel, then switches for good (total time at most twice that of the better choice
in hindsight). A process whose compiled kernel is already loaded (for example by the
nearest-neighbour search, which is always compiled) uses it directly.

``TRAJSIG_DTW_KERNEL=numpy`` or ``=compiled`` in the environment (or :func:`set_mode`) fixes
the choice; the default is ``auto``.
"""

from __future__ import annotations

import os
import threading
from contextlib import AbstractContextManager

from trajsig.signature.lazy_jit import KERNEL_MODES, LazyKernel, checked_mode, fixed_mode, rental_choice

MODES = KERNEL_MODES
LOAD_S = 1.5
"""Wall s to import numba and load the kernels from a warm cache (bench/results/dtw.md)."""
COMPILE_S = 12.0
"""Wall s to compile the kernels from an empty cache (bench/results/dtw.md)."""
WAVEFRONT_S_PER_CELL = 40e-9
WAVEFRONT_S_PER_DIAGONAL = 30e-6
"""The wavefront's measured cost model (CPU s per band cell and per anti-diagonal)."""

WAVEFRONT_MAX_CELLS = 4_000_000
"""Largest skewed array, (P + Q) × P cells, that the wavefront allocates (about seven float64
arrays of it: 220 MB at this size); larger calls take the compiled kernel (one byte per band
cell)."""

_lock = threading.Lock()
_state = {"mode": os.environ.get("TRAJSIG_DTW_KERNEL", "auto"), "spent": 0.0, "price": None}


def set_mode(mode: str) -> None:
    """Fix the implementation: ``"auto"`` (the rule above), ``"numpy"`` or ``"compiled"``."""
    _state["mode"] = checked_mode(mode)


def using(mode: str) -> AbstractContextManager[None]:
    """``with using("numpy"):`` runs a block under a fixed mode (:func:`set_mode`), then restores
    the previous one."""
    return fixed_mode(_state, mode)


def predicted_seconds(cells: int, diagonals: int) -> float:
    """Predicted wall s of one wavefront run over ``cells`` band cells and ``diagonals``
    anti-diagonals."""
    return cells * WAVEFRONT_S_PER_CELL + diagonals * WAVEFRONT_S_PER_DIAGONAL


def use_compiled(kernels: tuple[LazyKernel, ...], predicted: float, skewed_cells: int = 0) -> bool:
    """Whether the next call should run the compiled ``kernels`` (see the module docstring).

    Parameters
    ----------
    kernels : tuple of LazyKernel
        The compiled kernels the call would run.
    predicted : float
        Predicted wall s of the call on the wavefront (:func:`predicted_seconds`).
    skewed_cells : int
        (P + Q) × P, the size of the wavefront's arrays; above :data:`WAVEFRONT_MAX_CELLS` the
        compiled kernel runs whatever the mode.
    """
    if skewed_cells > WAVEFRONT_MAX_CELLS:
        return True
    return rental_choice(_state, _lock, kernels,
                         lambda: LOAD_S if all(k.cache_index_exists() for k in kernels) else COMPILE_S,
                         lambda: _state["spent"] + predicted)


def charge(seconds: float) -> None:
    """Add the wall s of a wavefront run to the process' total."""
    with _lock:
        _state["spent"] += seconds
