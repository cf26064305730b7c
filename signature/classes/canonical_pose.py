"""The pose (start point, initial Frenet frame) a class model generates in, following the model's
recognition invariance (docs/matching.md, "Generating from a model").

A model learnt with ``--invariance yaw`` or ``rotation`` treats the recordings' orientation about
the vertical (or all orientation) as a nuisance, and translation is always removed; so the pose of
one training recording means nothing, and ``generate`` starts from a canonical one instead:

- ``none`` (or the paper's signature as features): the reference recording's own pose, as recorded;
- ``yaw``: start at the origin; the reference recording's initial frame turned about the up
  direction so that its tangent's horizontal part points along the canonical heading (the +x
  axis of the gravity frame of :func:`~trajsig.signature.matching.motion_features.gravity_frame`:
  +x of the data for up = +y or +z). Tilt against gravity is kept: "high arm wave" stays high;
- ``rotation``: start at the origin, initial frame the identity (T = +x, N = +y, B = +z).

Two models learnt from the same recordings turned differently (about the vertical for ``yaw``,
any rotation for ``rotation``) thus generate the same trajectory.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.matching.motion_features import INVARIANCES, gravity_frame, parse_up

POSES = ("auto", "recorded", "canonical")
"""``generate --pose``: ``auto`` follows the model's invariance (:func:`model_invariance`)."""


def model_invariance(recognition: Mapping[str, Any]) -> str:
    """The invariance stored in a model's recognition options (``"none"`` for the paper's
    signature as features or a model without recognition options)."""
    feats = recognition.get("features") if recognition else None
    if isinstance(feats, Mapping):
        inv = str(feats.get("invariance", "none"))
        if inv not in INVARIANCES:
            raise InputError(f"unknown invariance {inv!r} in the model's recognition options")
        return inv
    return "none"


def model_up(recognition: Mapping[str, Any]) -> np.ndarray:
    """The up direction (3,) stored with the model (``learn --up``), else the default +y."""
    up = recognition.get("up") if recognition else None
    return parse_up(None if up is None else [float(v) for v in up])


def canonical_pose(frame: np.ndarray | None, invariance: str,
                   up: Sequence[float] | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(start (3,), frame (3, 3) columns [T N B]) of the canonical pose for ``invariance``
    ``"yaw"`` or ``"rotation"`` (module docstring).

    Parameters
    ----------
    frame : ndarray, shape (3, 3), or None
        The reference recording's initial Frenet frame (columns T, N, B); None: the identity.
    invariance : str
        ``"yaw"`` or ``"rotation"``.
    up : array-like, shape (3,), or None
        The recordings' up direction (None: +y).

    Raises
    ------
    InputError
        Another invariance, or a bad up direction.
    """
    start = np.zeros(3)
    if invariance == "rotation":
        return start, np.eye(3)
    if invariance != "yaw":
        raise InputError(f"a canonical pose needs invariance yaw or rotation, got {invariance!r}")
    f = np.eye(3) if frame is None else np.asarray(frame, dtype=np.float64).reshape(3, 3)
    g = gravity_frame(parse_up(None if up is None else list(np.asarray(up, dtype=np.float64))))
    fg = g @ f
    h = fg[:2, 0]
    if np.hypot(*h) < 1e-9 * max(1.0, float(np.linalg.norm(fg[:, 0]))):
        h = fg[:2, 1]   # vertical tangent: the normal gives the heading
    th = float(np.arctan2(h[1], h[0]))
    c, s = np.cos(th), np.sin(th)
    rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])   # turns by -th about +z
    return start, g.T @ rz @ fg


def generation_pose(start: np.ndarray | None, frame: np.ndarray | None, recognition: Mapping[str, Any],
                    pose: str = "auto") -> tuple[np.ndarray | None, np.ndarray | None]:
    """The (start, frame) a model generates from: the recorded pose (``start``, ``frame``
    unchanged) or the canonical one of the model's invariance (:data:`POSES`)."""
    if pose not in POSES:
        raise InputError(f"pose must be one of {', '.join(POSES)}, got {pose!r}")
    inv = model_invariance(recognition)
    if pose == "recorded" or (pose == "auto" and inv == "none"):
        return start, frame
    return canonical_pose(frame, "rotation" if inv == "none" else inv, model_up(recognition))
