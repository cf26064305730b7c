"""Matching signatures and trajectories: DTW (Wu & Li 2010, Eq. 15), its costs and exact k-NN
search, rotation-aligned matching, comparison and rigid alignment (docs/matching.md)."""

from trajsig.signature.matching.alignment import AlignmentResult, align, aligned_errors, kabsch
from trajsig.signature.matching.compare import ComparisonResult, compare_signatures, compare_trajectories
from trajsig.signature.matching.dtw import METRICS, STEPS, DTWResult, as_sequence, band, dtw, dtw_distance
from trajsig.signature.matching.dtw_cost import (
    DEFAULT_SCALING,
    FeatureScaling,
    arc_length,
    fit_channel_scaling,
    resample_arc_length,
    signature_features,
)
from trajsig.signature.matching.dtw_search import (
    SearchResult,
    TemplateSet,
    build_templates,
    knn,
    lower_bounds,
    nearest,
)

__all__ = [
    "DEFAULT_SCALING", "METRICS", "STEPS", "AlignmentResult", "ComparisonResult", "DTWResult",
    "FeatureScaling", "SearchResult", "TemplateSet", "align", "aligned_errors", "arc_length",
    "as_sequence", "band", "build_templates", "compare_signatures", "compare_trajectories", "dtw",
    "dtw_distance", "fit_channel_scaling", "kabsch", "knn", "lower_bounds", "nearest",
    "resample_arc_length", "signature_features",
]
