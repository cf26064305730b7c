"""Matching signatures and trajectories: DTW (Wu & Li 2010, Eq. 15), its costs and exact k-NN
search, rotation-aligned matching, comparison and rigid alignment (docs/matching.md).

The public names other than the DTW function's are imported from their modules on first use
(PEP 562), so importing one module of the package (e.g. ``alignment`` for the pose fit of
``trajsig describe``) does not import the others (the k-NN search, the costs, ...)."""

from __future__ import annotations

import importlib

# Eager: the function ``dtw`` shares its name with its module, and importing a submodule binds
# the module to the package attribute; this import binds the function over it once and for all.
from trajsig.signature.matching.dtw import METRICS, STEPS, DTWResult, as_sequence, band, dtw, dtw_distance

_LAZY = {
    **dict.fromkeys(("AlignmentResult", "align", "aligned_errors", "kabsch"), "alignment"),
    **dict.fromkeys(("ComparisonResult", "compare_signatures", "compare_trajectories"), "compare"),
    **dict.fromkeys(("DEFAULT_SCALING", "FeatureScaling", "arc_length", "fit_channel_scaling",
                     "resample_arc_length", "signature_features"), "dtw_cost"),
    **dict.fromkeys(("SearchResult", "TemplateSet", "build_templates", "knn", "lower_bounds",
                     "nearest"), "dtw_search"),
}
"""Public name -> module of this package that defines it."""

__all__ = [
    "DEFAULT_SCALING", "METRICS", "STEPS", "AlignmentResult", "ComparisonResult", "DTWResult",
    "FeatureScaling", "SearchResult", "TemplateSet", "align", "aligned_errors", "arc_length",
    "as_sequence", "band", "build_templates", "compare_signatures", "compare_trajectories", "dtw",
    "dtw_distance", "fit_channel_scaling", "kabsch", "knn", "lower_bounds", "nearest",
    "resample_arc_length", "signature_features",
]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
