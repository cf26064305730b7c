"""Trajectory reproduction from a signature (Wu & Li 2010, Sections 3-4): Frenet-frame
integrators, speed recovery, invariant variants, GMR class reproduction and the one
reproduction assessor (:func:`assess_reproduction`).

Pure numerics on top of ``signature``: numpy and scipy. Never imports OpenCV or Rerun.

    >>> from trajsig.reproduce import Variant, reproduce
    >>> rep = reproduce(sig, Variant(scale=0.5, reverse=True))

The account of the method, with the paper's equation numbers, is ``docs/reproduction.md``.
"""

from trajsig.reproduce.assess import Assessment, assess_reproduction
from trajsig.reproduce.describe import describe_posed
from trajsig.reproduce.integrators import Integrator
from trajsig.reproduce.pose import fit_pose, with_fitted_pose
from trajsig.reproduce.reproduce import Reproduction, reproduce, reproduce_full
from trajsig.reproduce.speed import SpeedSource, recover_speed, resolve_speed
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import ResampleMethod

__all__ = [
    "Assessment",
    "Integrator",
    "Reproduction",
    "ResampleMethod",
    "SpeedSource",
    "Variant",
    "assess_reproduction",
    "describe_posed",
    "fit_pose",
    "recover_speed",
    "reproduce",
    "reproduce_full",
    "resolve_speed",
    "with_fitted_pose",
]
