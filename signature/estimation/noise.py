"""Position-noise level, sample spacing, and the polyfit window chosen from them: one import
place for both halves, whose own docstrings give the method.

- :mod:`.noise_level`: σ_p robustly from finite differences of orders 2..10
  (:func:`noise_sigma`), the point cloud's extent and the median sample spacing.
- :mod:`.window_choice`: per derivative order, the local-fit window and degree of least
  estimated mean squared error (:func:`choose_windows`; its interior measurement
  :mod:`.window_interior`, its measured edge rule :mod:`.window_edge`).

Every name is re-exported here.
"""

from trajsig.signature.estimation.noise_level import (
    CHI2_3_MEDIAN,
    MAD_TO_SIGMA,
    MAX_NOISE_WINDOWS,
    PLATEAU_TOL,
    _difference_stencils,
    _mad_sigma,
    extent,
    finite_median,
    median_spacing,
    noise_sigma,
)
from trajsig.signature.estimation.window_choice import (
    LONG_INPUT,
    WindowChoice,
    _binormals,
    _candidates,
    _centres,
    _pick,
    choose_windows,
)
from trajsig.signature.estimation.window_edge import (
    EDGE_REF_EXTRA,
    _edge_choice,
    _edge_norms,
    _edge_tables,
    _split_edges,
)
from trajsig.signature.estimation.window_interior import (
    _centred_fit,
    _interior_mse,
    _interior_sq,
    _interior_sq_general,
    _interior_tables,
    _reference,
)

__all__ = [
    "CHI2_3_MEDIAN",
    "EDGE_REF_EXTRA",
    "LONG_INPUT",
    "MAD_TO_SIGMA",
    "MAX_NOISE_WINDOWS",
    "PLATEAU_TOL",
    "WindowChoice",
    "_binormals",
    "_candidates",
    "_centred_fit",
    "_centres",
    "_difference_stencils",
    "_edge_choice",
    "_edge_norms",
    "_edge_tables",
    "_interior_mse",
    "_interior_sq",
    "_interior_sq_general",
    "_interior_tables",
    "_mad_sigma",
    "_pick",
    "_reference",
    "_split_edges",
    "choose_windows",
    "extent",
    "finite_median",
    "median_spacing",
    "noise_sigma",
]
