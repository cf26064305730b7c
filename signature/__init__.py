"""Trajectories, smoothing, signature estimation (Wu & Li 2010, Eq. 1), DTW matching and GMM
class signatures.

Pure numerics: numpy, scipy, PyWavelets, scikit-learn. Never imports OpenCV or Rerun.
"""

from trajsig.signature.errors import FileFormatError, InputError, TooShortError
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import CHANNELS, Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

_LAZY = {
    "DescribeOptions": "trajsig.signature.estimation.options",
    "Estimator": "trajsig.signature.estimation.options",
    "GapPolicy": "trajsig.signature.estimation.options",
    "Pose": "trajsig.signature.estimation.options",
    "describe": "trajsig.signature.estimation.describe",
    "describe_trajectory": "trajsig.signature.estimation.describe_path",
}
"""Public names of the estimation stack, imported on first use (keeps ``import trajsig.signature``
free of scipy, PyWavelets and numba for the light users: file readers, the CLI)."""


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CHANNELS",
    "DescribeOptions",
    "Estimator",
    "FileFormatError",
    "GapPolicy",
    "InputError",
    "Pose",
    "Signature",
    "TooShortError",
    "Trajectory",
    "describe",
    "describe_trajectory",
    "load_signature",
    "load_trajectory",
    "save_signature",
    "save_trajectory",
]
