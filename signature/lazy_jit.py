"""Kernels compiled by numba only when the work pays for it (start-up: importing numba and loading
a cached kernel costs about 0.5–1 s of CPU, compiling one cold several seconds).

:func:`lazy_jit` wraps a plain Python kernel (written in numba's subset). A call whose work
(``size(*args)``) is below ``min_size`` runs that same Python function uncompiled, and numba is not
imported; the first call at or above it imports numba and compiles the kernel (``numba.njit``
with the given options, e.g. ``cache=True``); from then on every call in the process runs
compiled. There is one implementation per kernel: the compiled and the Python path execute the
same code (``py_func``), so without ``fastmath`` they do the same IEEE operations.

Kernels may call other :func:`lazy_jit` kernels: the compiled one sees the callee's compiled
dispatcher (its globals are a copy of the module's with every :class:`LazyKernel` replaced by its
compiled version); the Python path calls the callee's wrapper, which runs it in Python unless it is
already compiled.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import threading
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

NEVER = math.inf
"""``min_size`` of a helper that compiles only as the callee of a compiled kernel."""

_any_compiled = [False]  # set once a LazyKernel got its dispatcher in this process


def any_compiled() -> bool:
    """True once some :class:`LazyKernel` has got its numba dispatcher in this process (its first
    call, right after, compiles it or loads it from numba's cache): numba's typing and code
    generator are then set up, so a further cached kernel loads in milliseconds (the first one
    pays ~0.25 s CPU for that set-up)."""
    return _any_compiled[0]


KERNEL_MODES = ("auto", "numpy", "compiled")
"""How a caller with a numpy and a compiled implementation chooses (``state["mode"]`` of
:func:`fixed_mode`): by its own rule, or always the one named."""


def checked_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`KERNEL_MODES`, else ValueError."""
    if mode not in KERNEL_MODES:
        raise ValueError(f"mode must be one of {', '.join(KERNEL_MODES)}, got {mode!r}")
    return mode


@contextmanager
def fixed_mode(state: dict[str, Any], mode: str) -> Iterator[None]:
    """Run a block with ``state["mode"] = mode`` (checked), then restore the previous mode."""
    before = state["mode"]
    state["mode"] = checked_mode(mode)
    try:
        yield
    finally:
        state["mode"] = before


def rental_choice(state: dict[str, Any], lock: threading.Lock, kernels: tuple[LazyKernel, ...],
                  price: Callable[[], float], booked: Callable[[], float],
                  surcharge: Callable[[], float] = lambda: 0.0) -> bool:
    """The ski-rental choice of a caller with a numpy and a compiled implementation: the mode
    named in ``state["mode"]`` unless it is ``auto``; then compiled if ``kernels`` already are,
    else once ``booked()`` (what numpy has cost or the kernels would have saved, plus the next
    call's share, wall s) reaches the price of getting them: ``price()`` (wall s; computed once
    and kept in ``state["price"]``) plus ``surcharge()`` (wall s, evaluated at every call: a part
    that can change during the process, e.g. numba's import until something imports it)."""
    mode = state["mode"]
    if mode != "auto":
        return mode == "compiled"
    if all(k.is_compiled for k in kernels):
        return True
    with lock:
        if state["price"] is None:  # a few stat calls, once per process
            state["price"] = price()
        return booked() >= state["price"] + surcharge()


def first_length(*args: Any) -> int:
    """Work of a call: the length of its first argument (samples, bytes, rows)."""
    return len(args[0])


def no_work(*args: Any) -> int:
    """Work of a scalar helper's call: 0 (below any threshold)."""
    return 0


class LazyKernel:
    """A Python kernel run as is below ``min_size`` and compiled by numba at or above it.

    Parameters
    ----------
    py_func : callable
        The kernel, in numba's nopython subset (it also runs as plain Python).
    min_size : float
        Smallest work (``size(*args)``) that compiles the kernel; :data:`NEVER` for helpers.
    size : callable
        ``size(*args) -> int``, the work of a call.
    options : dict
        Keyword arguments of ``numba.njit`` (``cache``, ``nogil``, ...).
    """

    def __init__(self, py_func: Callable[..., Any], min_size: float, size: Callable[..., int],
                 options: dict[str, Any]) -> None:
        self.py_func = py_func
        self.min_size = min_size
        self._size = size
        self._options = options
        self._dispatcher: Any = None
        self._lock = threading.Lock()
        functools.update_wrapper(self, py_func)

    @property
    def is_compiled(self) -> bool:
        """True once numba has compiled (or loaded from its cache) this kernel in this process."""
        return self._dispatcher is not None

    def cache_index_exists(self) -> bool:
        """Whether numba's on-disk cache probably holds this kernel, checked without importing numba.

        Looks for the kernel's index file (``<module>.<name>-<line>.py<XY>.nbi``) where numba's
        locators put it: ``NUMBA_CACHE_DIR``, the ``__pycache__`` folder beside the source, the
        user-wide cache (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``numba``), and requires it to
        be no older than the source. numba itself also checks the source's content hash and its
        own version, so a True here can still mean a compile (as if there were no check).
        """
        src = os.path.abspath(self.py_func.__code__.co_filename)
        try:
            src_mtime = os.stat(src).st_mtime
        except OSError:
            return False
        name = (f"{os.path.splitext(os.path.basename(src))[0]}.{self.py_func.__qualname__}-"
                f"{self.py_func.__code__.co_firstlineno}.py{sys.version_info[0]}{sys.version_info[1]}"
                f"{getattr(sys, 'abiflags', '')}.nbi")
        import hashlib  # here: OpenSSL's load is ~10 ms of every start-up otherwise

        folder = os.path.dirname(src)
        sub = f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"
        user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        places = [os.path.join(folder, "__pycache__"), os.path.join(user, "numba", sub)]
        if os.environ.get("NUMBA_CACHE_DIR"):
            places = [os.path.join(os.environ["NUMBA_CACHE_DIR"], sub)]
        for place in places:
            try:
                if os.stat(os.path.join(place, name)).st_mtime >= src_mtime:
                    return True
            except OSError:
                continue
        return False

    def __call__(self, *args: Any) -> Any:
        if self._dispatcher is not None:
            return self._dispatcher(*args)
        if self._size(*args) < self.min_size:
            return self.py_func(*args)
        return self.compiled()(*args)

    def compiled(self) -> Any:
        """The numba dispatcher of the kernel (numba imported and the kernel compiled on first use)."""
        with self._lock:
            if self._dispatcher is None:
                import numba

                f = self.py_func
                glb = dict(f.__globals__)
                for name in f.__code__.co_names:
                    if isinstance(glb.get(name), LazyKernel):
                        glb[name] = glb[name].compiled()
                fn = types.FunctionType(f.__code__, glb, f.__name__, f.__defaults__, f.__closure__)
                fn.__qualname__, fn.__module__, fn.__doc__ = f.__qualname__, f.__module__, f.__doc__
                self._dispatcher = numba.njit(**self._options)(fn)
                _any_compiled[0] = True
        return self._dispatcher


def lazy_jit(min_size: float = NEVER, size: Callable[..., int] = first_length,
             **options: Any) -> Callable[[Callable[..., Any]], LazyKernel]:
    """Decorator: ``@lazy_jit(min_size=N, cache=True)`` makes the function a :class:`LazyKernel`.

    Parameters
    ----------
    min_size : float
        Work at which compiling pays (measured per kernel: the crossover of the Python run time
        and numba's import plus cached load); 0: compile on the first call (numba is still not
        imported before it); :data:`NEVER` (default) for helpers called only from other kernels.
    size : callable
        The work of a call from its arguments (default :func:`first_length`).
    **options
        ``numba.njit`` options.
    """
    def wrap(py_func: Callable[..., Any]) -> LazyKernel:
        return LazyKernel(py_func, min_size, size if 0 < min_size < NEVER else no_work, options)

    return wrap
