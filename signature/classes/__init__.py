"""Motion classes: GMM cluster signatures (Wu & Li 2010, Sections 2.3, 3.2), their files, and
recognition by DTW nearest neighbour or class likelihood (docs/matching.md)."""

from trajsig.signature.classes.asinh_scaling import SIG_CHANNELS, AsinhScaling
from trajsig.signature.classes.class_model import (
    DEFAULT_COMPONENTS,
    FEATURES,
    MODEL_FORMAT,
    MODEL_FORMAT_VERSION,
    NORMALISATIONS,
    ClassModel,
    Instance,
    align_rows,
    fit_class_model,
    gmm_log_density,
    medoid,
    prepare_instance,
)
from trajsig.signature.classes.classify import (
    METHODS,
    DTWClassifier,
    Prediction,
    class_log_likelihoods,
    classify,
    classify_likelihood,
    describe_for_class,
    describe_like,
    dtw_options,
)
from trajsig.signature.classes.model_io import load_models, save_models
from trajsig.signature.classes.model_set import ClassModelSet, Template, fit_class_models

__all__ = [
    "DEFAULT_COMPONENTS", "FEATURES", "METHODS", "MODEL_FORMAT", "MODEL_FORMAT_VERSION",
    "NORMALISATIONS", "SIG_CHANNELS", "AsinhScaling", "ClassModel", "ClassModelSet",
    "DTWClassifier", "Instance", "Prediction", "Template", "align_rows", "class_log_likelihoods",
    "classify", "classify_likelihood", "describe_for_class", "describe_like", "dtw_options",
    "fit_class_model", "fit_class_models", "gmm_log_density", "load_models", "medoid",
    "prepare_instance", "save_models",
]
