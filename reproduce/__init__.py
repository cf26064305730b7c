"""Trajectory reproduction from a signature (Wu & Li 2010, Sections 3-4): Frenet-frame
integrators, speed recovery, invariant variants, GMR class reproduction and the one
reproduction assessor (:func:`assess_reproduction`).

Pure numerics on top of ``signature``: numpy and scipy. Never imports OpenCV or Rerun.

    >>> from trajsig.reproduce import Variant, reproduce
    >>> rep = reproduce(sig, Variant(scale=0.5, reverse=True))

The account of the method, with the paper's equation numbers, is ``docs/reproduction.md``.
"""

from trajsig.reproduce.reproduce import Reproduction, reproduce, reproduce_full

_LAZY = {
    "Assessment": "trajsig.reproduce.assess",
    "assess_reproduction": "trajsig.reproduce.assess",
    "describe_posed": "trajsig.reproduce.describe",
    "Integrator": "trajsig.reproduce.integrators",
    "fit_pose": "trajsig.reproduce.pose",
    "with_fitted_pose": "trajsig.reproduce.pose",
    "SpeedSource": "trajsig.reproduce.speed",
    "recover_speed": "trajsig.reproduce.speed",
    "resolve_speed": "trajsig.reproduce.speed",
    "Variant": "trajsig.reproduce.variant",
    "ResampleMethod": "trajsig.reproduce.variants",
}
"""The other public names, each imported from its module on first use (PEP 562), so that
``import trajsig.reproduce.describe`` (the describe command) loads neither the assessor nor its
DTW comparison. ``reproduce`` stays eager: the function shares its module's name, and an
imported submodule would shadow a lazy name."""


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
