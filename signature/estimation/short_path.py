"""Whether describe()'s short-curve stages run numpy or their compiled kernels (the window choice's
measured edge table, :mod:`.window_edge_kernel`, and interior measurement,
:mod:`.window_interior_kernel`; :data:`window_choice.SHORT_KERNELS`; and the fits pass,
:mod:`.short_pass`, :data:`short_pass.ALL_KERNELS`): a ski-rental rule, as
:mod:`~trajsig.signature.matching.dtw_engine`'s. :func:`window_choice.choose_windows` asks once
per call (uniform timestamps), so both stages of a call run the same side; the fits pass asks
after it (over both stages' kernels) and books its own numpy time (``charge(..., share=)``).

A compiled kernel costs a one-off price per process: numba's import (unless something else
already imported it) plus loading the kernel from numba's on-disk cache, or compiling it when the
cache has none. One `trajsig describe` of a short trajectory would never earn that back; `learn`
and `classify`, which describe thousands of short signs in one process, do. So a process runs
numpy and adds up what the compiled kernels would have saved (the numpy wall time of each window
choice times :data:`SAVED_FRACTION`); once that total plus the next call's saving reaches the price it
switches for good (total time at most about twice that of the better choice in hindsight). A
process where the kernel is already compiled uses it directly. At the measured price (~0.75 s
wall: import + cached load) and saving (~0.30 of a ~5 ms window choice at 200 samples) a process
switches after roughly 500 such calls. Below :data:`MIN_SAMPLES` samples (not measured) calls book
nothing (:data:`SAVED_SHARES`) and run numpy even once the kernels are compiled.

``TRAJSIG_SHORT_KERNEL=numpy`` or ``=compiled`` in the environment (or :func:`set_mode`, or
:func:`using`) fixes the choice; the default is ``auto``.
"""

from __future__ import annotations

import itertools
import os
import sys
import threading
from contextlib import AbstractContextManager

from trajsig.signature.lazy_jit import LazyKernel, checked_mode, fixed_mode, rental_choice

NUMBA_IMPORT_S = 0.3
"""Wall s of numba's import in a process that has imported numpy and trajsig but not numba
(0.29–0.44 s wall, 0.15–0.17 s CPU in 5 fresh processes, session 11:
bench/results/short_kernel.md part 2; the value is the table's typical wall, below its slowest
run; session 10's 0.63–1.30 s were measured before numpy's import, so they held it)."""
KERNEL_LOAD_S = 0.45
"""Wall s to load the short kernels from a warm numba cache, numba already imported: the window
choice's (:data:`window_choice.SHORT_KERNELS`) 0.46–0.62 s wall, 0.23–0.26 s CPU in 5 fresh
processes (the first cached load in a process starting numba's code generator; session 11,
bench/results/short_kernel.md part 2); with the fits pass's (session 13, the first compiled
describe() minus a numpy one) 0.69–0.96 s wall, 0.27–0.30 s CPU at load 11. The value is at the
fast end of the quiet wall range, so the rule waits slightly less than the slowest run would
justify; session 10's 1.5–3.1 s held the import of numpy and trajsig."""
KERNEL_COMPILE_S = 20.0
"""Wall s to compile them from an empty cache: with the fits pass's kernel (session 13,
:data:`short_pass.ALL_KERNELS`) 23.1 s wall, 8.6 s CPU at load 11 (bench/results/short_kernel.md
part 2); the window choice's alone 9.37 s wall (4.58 s CPU), and 4.6, 13.4 and 13.8 s wall
(4.5–5.0 s CPU) at load 6–12 in session 11 (the wall scatters with the VM's steal)."""
SAVED_FRACTION = 0.30
"""Share of a numpy window choice's time that the compiled kernels save (in one process, calls
alternating, bench/bench_short_kernel.py part 1, session 12 (short22) after the rounding check,
the candidate scan and the tie check were compiled too: 0.30 / 0.33 at 30 samples, 0.36 / 0.32 at
50, 0.30 / 0.35 at 100, 0.30 / 0.32 at 200, 0.32 / 0.29 at 1000 in two runs at load 13–14; the
value is below their median, 0.32; session 11: 0.04–0.24, the rounding check then in numpy)."""
SAVED_SHARES = ((29, 0.0), (30, SAVED_FRACTION), (200, SAVED_FRACTION))
"""(samples, share saved) below 200 samples: :func:`charge` books the share interpolated
linearly in this table: :data:`SAVED_FRACTION` from :data:`MIN_SAMPLES` on (the measured shares
do not fall with the length there, see above), nothing below, where auto runs numpy anyway."""
MIN_SAMPLES = 30
"""In mode ``auto`` a window choice of fewer samples runs numpy even once the kernels are
compiled: the shortest length measured (bench/bench_short_kernel.py part 1: 0.30–0.33 of the
window choice saved at 30 samples). Until session 11 it was 50, when the kernels saved 0.04–0.09
at 30–50 samples. Most real signs are short (the Auslan recordings: median 54 samples, 93 %
below 80)."""

_lock = threading.Lock()
_state = {"mode": os.environ.get("TRAJSIG_SHORT_KERNEL", "auto"), "saved": 0.0, "last": 0.0,
          "price": None}


def set_mode(mode: str) -> None:
    """Fix the implementation: ``"auto"`` (the rule above), ``"numpy"`` or ``"compiled"``."""
    _state["mode"] = checked_mode(mode)


def mode() -> str:
    """The current mode: ``"auto"``, ``"numpy"`` or ``"compiled"`` (``TRAJSIG_SHORT_KERNEL``,
    :func:`set_mode`, :func:`using`), for other stages that follow the same switch."""
    return str(_state["mode"])


def using(mode: str) -> AbstractContextManager[None]:
    """``with using("numpy"):`` runs a block under a fixed mode (:func:`set_mode`), then restores
    the previous one."""
    return fixed_mode(_state, mode)


def import_seconds() -> float:
    """Predicted wall s of numba's import: 0 once something in the process (e.g. the DTW search)
    has imported it, else :data:`NUMBA_IMPORT_S`. Evaluated at every call."""
    return 0.0 if "numba" in sys.modules else NUMBA_IMPORT_S


def price_seconds(kernels: tuple[LazyKernel, ...]) -> float:
    """Predicted wall s to get ``kernels`` ready once numba is imported: their cached load, or
    their compilation when numba's cache has no index for them (a few stat calls: computed once
    per process)."""
    return KERNEL_LOAD_S if all(k.cache_index_exists() for k in kernels) else KERNEL_COMPILE_S


def use_compiled(kernels: tuple[LazyKernel, ...], samples: int | None = None) -> bool:
    """Whether the next window choice runs the compiled ``kernels`` (see the module docstring).

    Parameters
    ----------
    kernels : tuple of LazyKernel
        The compiled kernels the call would run (:data:`window_choice.SHORT_KERNELS`).
    samples : int, optional
        The trajectory's length; below :data:`MIN_SAMPLES` mode ``auto`` runs numpy.

    Returns
    -------
    bool
        True once the savings booked by :func:`charge` plus the next call's (predicted as the
        last numpy call's) reach :func:`price_seconds` + :func:`import_seconds`, or when the
        kernels are already compiled in this process (mode ``auto``, from :data:`MIN_SAMPLES`
        samples); the fixed mode otherwise.
    """
    if samples is not None and samples < MIN_SAMPLES and _state["mode"] == "auto":
        return False
    return rental_choice(_state, _lock, kernels, lambda: price_seconds(kernels),
                         lambda: _state["saved"] + _state["last"], import_seconds)


def saved_share(samples: int | None) -> float:
    """The share of a numpy window choice of ``samples`` samples that the kernels save:
    :data:`SAVED_SHARES` interpolated, :data:`SAVED_FRACTION` from 200 samples on (and when the
    length is not given)."""
    if samples is None or samples >= SAVED_SHARES[-1][0]:
        return SAVED_FRACTION
    for (n0, s0), (n1, s1) in itertools.pairwise(SAVED_SHARES):
        if samples < n1:
            return s0 + (s1 - s0) * max(samples - n0, 0) / (n1 - n0)
    return SAVED_FRACTION


def charge(seconds: float, samples: int | None = None, share: float | None = None) -> None:
    """Book a numpy window choice of ``seconds`` wall (of ``samples`` samples): the compiled
    kernels would have saved :func:`saved_share` of it (or ``share``: another stage's measured
    share, e.g. :data:`short_pass.SAVED_FRACTION`; nothing below :data:`MIN_SAMPLES` samples
    either way)."""
    if share is not None and samples is not None and samples < MIN_SAMPLES:
        share = 0.0
    with _lock:
        _state["last"] = (saved_share(samples) if share is None else share) * seconds
        _state["saved"] += _state["last"]


def reset() -> None:
    """Forget the process' booked savings and price (tests)."""
    with _lock:
        _state.update(saved=0.0, last=0.0, price=None)
