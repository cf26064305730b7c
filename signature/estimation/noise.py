"""Position-noise level, sample spacing, and the polyfit window chosen from them: one import
place for both halves, whose own docstrings give the method.

- :mod:`.noise_level`: σ_p robustly from finite differences of orders 2..10
  (:func:`noise_sigma`), the point cloud's extent and the median sample spacing.
- :mod:`.window_choice`: per derivative order, the local-fit window and degree of least
  estimated mean squared error (:func:`choose_windows`; its interior measurement
  :mod:`.window_interior`, its measured edge rule :mod:`.window_edge`).

Their public names are re-exported here (the private helpers stay in their own modules).
"""

from trajsig.signature.estimation.noise_level import (
    CHI2_3_MEDIAN,
    MAD_TO_SIGMA,
    MAX_NOISE_WINDOWS,
    PLATEAU_TOL,
    extent,
    finite_median,
    median_spacing,
    noise_sigma,
)
from trajsig.signature.estimation.window_choice import LONG_INPUT, WindowChoice, choose_windows
from trajsig.signature.estimation.window_edge import EDGE_REF_EXTRA

__all__ = [
    "CHI2_3_MEDIAN",
    "EDGE_REF_EXTRA",
    "LONG_INPUT",
    "MAD_TO_SIGMA",
    "MAX_NOISE_WINDOWS",
    "PLATEAU_TOL",
    "WindowChoice",
    "choose_windows",
    "extent",
    "finite_median",
    "median_spacing",
    "noise_sigma",
]
