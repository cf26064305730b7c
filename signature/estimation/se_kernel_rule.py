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
"""

from __future__ import annotations

from trajsig.signature.estimation import short_path
from trajsig.signature.lazy_jit import LazyKernel

COLD_FACTOR = 5
"""Without a cached kernel the size threshold is this many times higher: compiling ``_var_loop``
costs ~5× its cached load (2.0 against 0.39 s CPU, module docstring)."""


def use_compiled(kernel: LazyKernel, samples: int, min_samples: float,
                 unloaded_min: float | None = None) -> bool:
    """Whether a call of ``samples`` samples runs ``kernel`` compiled (module docstring);
    ``min_samples`` the loop's size threshold with a cached kernel once numba is imported,
    ``unloaded_min`` the one while it is not (None: ``min_samples``)."""
    mode = short_path.mode()
    if mode != "auto":
        return mode == "compiled"
    if kernel.is_compiled:
        return True
    if unloaded_min is not None and short_path.import_seconds() > 0.0:  # numba not imported yet
        min_samples = max(min_samples, unloaded_min)
    if samples < min_samples:
        return False
    return samples >= COLD_FACTOR * min_samples or kernel.cache_index_exists()
