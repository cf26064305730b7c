"""Position-noise level, sample spacing, and the polyfit window chosen from them.

σ_p is estimated robustly from finite differences (docs/estimation.md, Degeneracies): for white noise of
standard deviation σ per coordinate the k-th difference has standard deviation σ·√C(2k, k)
(√6 for k = 2); the median of the squared length of the 3-vector of unit-gain differences,
divided by the median of χ²₃ (2.366), estimates σ² rotation-invariantly. On a smooth, densely
sampled curve second differences also carry the curve's own curvature (κ·h²), which would read
as noise; higher differences suppress it by further factors of (κh)². :func:`noise_sigma`
therefore computes the estimates for k = 2..10 and takes the lowest order within 5 % of their
minimum (the minimum itself is biased low), unless an order is given.

The window rule (:func:`choose_windows`) picks, per derivative order, the local-fit window and
degree of least estimated mean squared error: the noise part is exact (σ² times the fit's noise
gain), the squared bias is measured on the data against a fit of two degrees higher.

Speed (uniform timestamps): the degree-p and degree-(p+2) fits of one window differ by the
window's orthonormal-polynomial terms p+1 and p+2 (:mod:`signature.estimation.ortho`), so one
projection of the data per half-width measures the bias of every candidate degree, and the
edge rule's fits of all degrees come from the same projections; the data-independent filter
norms are cached per candidate set. Non-uniform timestamps fit every candidate window against
the real times (:func:`polyfit.fit_at`).

The noise estimate lives in :mod:`.noise_level`, the window rule in :mod:`.window_choice`; every
name is re-exported here.
"""

from trajsig.signature.estimation.noise_level import (
    CHI2_3_MEDIAN,
    MAD_TO_SIGMA,
    MAX_NOISE_WINDOWS,
    PLATEAU_TOL,
    _difference_stencils,
    _mad_sigma,
    extent,
    median_spacing,
    noise_sigma,
)
from trajsig.signature.estimation.window_choice import (
    DEGREE_OFFSET,
    EDGE_REF_EXTRA,
    LONG_INPUT,
    WindowChoice,
    _binormals,
    _candidates,
    _centred_fit,
    _centres,
    _edge_choice,
    _edge_fits,
    _edge_rows,
    _edge_tables,
    _edge_weights,
    _interior_mse,
    _interior_sq,
    _interior_sq_general,
    _interior_tables,
    _pick,
    _reference,
    _split_edges,
    choose_windows,
)

__all__ = [
    "CHI2_3_MEDIAN",
    "DEGREE_OFFSET",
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
    "_edge_fits",
    "_edge_rows",
    "_edge_tables",
    "_edge_weights",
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
    "median_spacing",
    "noise_sigma",
]
