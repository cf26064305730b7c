"""Whether a compiled loop of the standard errors runs: the delta method
(:func:`signature.estimation.delta_method.delta_var`, ``_var_loop``) and the grid interpolation
(:func:`signature.estimation.se_grid.interpolate_grid`, ``_interpolate_rows``).

Both loops do the numpy path's operations on scalars, so they give the same bits, and the choice
is only one of cost. The rule is that of the other compiled kernels (:mod:`.short_path`,
:mod:`signature.lazy_jit`):

- ``TRAJSIG_SHORT_KERNEL=numpy`` / ``=compiled`` (or ``short_path.set_mode``/``using``) fixes the
  choice for these loops too;
- ``auto`` (the default): compiled once the kernel is compiled in the process. Otherwise, once
  something else in the process has imported numba (the τ smoothing's kernel, the window
  choice's, the DTW search), from the loop's size threshold when numba's on-disk cache holds
  the kernel (a cached load: 0.39 s CPU for ``_var_loop`` with numba's first dispatch, measured
  by se21 in session 11 at load 3–5), and only from :data:`COLD_FACTOR` × that size when it does
  not (a compile: ``_var_loop`` 2.0 s CPU, 6.4 s wall at load 5; ``_interpolate_rows`` 1.0 s
  CPU), so that a cold cache does not make the first 5·10⁴-sample call compile for seconds.
  While numba is not imported, only from the loop's own ``unloaded_min`` (numba's import, 0.15–0.18
  s CPU, on top): the size at which one call's saving pays for both, far beyond real
  trajectories (:data:`delta_method.UNLOADED_MIN`, :data:`se_grid.UNLOADED_MIN`), so the standard
  errors never import numba on their own.
- below the size threshold, once numba's code generator is already set up by another kernel
  (:func:`signature.lazy_jit.any_compiled`) and numba's cache holds the loop: a ski-rental. The
  loops then cost only their cached loads, :data:`LOADED_PRICE_S` together, so each numpy call
  books what its loop would have saved (samples × the loop's ``saved_per_sample``) in one
  account of both loops, and a loop runs compiled once the account reaches that price: in a
  process that already runs compiled kernels (the τ smoothing from ~10⁵ samples, the window
  choice after ~500 short calls, the DTW search) the standard errors follow after a few calls
  (at 10⁵ samples, ~3.1 ms saved a call: from the 4th call on).
"""

from __future__ import annotations

import threading

from trajsig.signature import lazy_jit
from trajsig.signature.estimation import short_path
from trajsig.signature.lazy_jit import LazyKernel

COLD_FACTOR = 5
"""Without a cached kernel the size threshold is this many times higher: compiling ``_var_loop``
costs ~5× its cached load (2.0 against 0.39 s CPU, module docstring)."""


LOADED_PRICE_S = 0.01
"""CPU s that the rental counts as the price of both loops once numba's code generator is set
up: their cached loads in the first compiled standard-error call of a process that had loaded
the τ smoothing kernel measured 9 ms CPU (16.6 against 7.3 ms for that call at 10⁵ samples;
session 13, load 7)."""

_account = [0.0]  # CPU s the compiled loops would have saved so far in this process
_lock = threading.Lock()


def use_compiled(kernel: LazyKernel, samples: int, min_samples: float,
                 unloaded_min: float | None = None, saved_per_sample: float = 0.0) -> bool:
    """Whether a call of ``samples`` samples runs ``kernel`` compiled (module docstring);
    ``min_samples`` the loop's size threshold with a cached kernel once numba is imported,
    ``unloaded_min`` the one while it is not (None: ``min_samples``); ``saved_per_sample`` the
    CPU s a sample of the compiled loop saves against numpy (0: no rental below the threshold)."""
    mode = short_path.mode()
    if mode != "auto":
        return mode == "compiled"
    if kernel.is_compiled:
        return True
    loaded = short_path.import_seconds() == 0.0
    if unloaded_min is not None and not loaded:  # numba not imported yet
        min_samples = max(min_samples, unloaded_min)
    if samples >= min_samples:
        return samples >= COLD_FACTOR * min_samples or kernel.cache_index_exists()
    if not (saved_per_sample > 0.0 and loaded and lazy_jit.any_compiled() and kernel.cache_index_exists()):
        return False
    with _lock:  # rent: book this call's saving, buy once the account reaches the price
        _account[0] += samples * saved_per_sample
        return _account[0] >= LOADED_PRICE_S


def reset() -> None:
    """Forget the booked savings (tests)."""
    with _lock:
        _account[0] = 0.0
