"""Trajectories, smoothing, signature estimation (Wu & Li 2010, Eq. 1), DTW matching and GMM
class signatures.

Pure numerics: numpy, scipy, PyWavelets, scikit-learn. Never imports OpenCV or Rerun.
"""

from trajsig.signature.errors import FileFormatError, InputError, TooShortError
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import CHANNELS, Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

__all__ = [
    "CHANNELS",
    "FileFormatError",
    "InputError",
    "Signature",
    "TooShortError",
    "Trajectory",
    "load_signature",
    "load_trajectory",
    "save_signature",
    "save_trajectory",
]
