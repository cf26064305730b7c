"""Matching features of a recorded motion, for recognition that holds across people and camera
placements (docs/matching.md, "Invariance").

A recording (t (N,), xyz (N, 3), its *up* direction) becomes a feature sequence (M, C) in four
steps, each a pure function:

1. :func:`gravity_frame` — rotate the positions so that ``up`` is +z (the minimal rotation taking
   ``up`` to +z; recordings with the same up get the same frame). Rotations about the vertical
   are then rotations about z.
2. :func:`smooth_positions` — Gaussian smoothing along time *of the position vector*: the same
   linear filter on each coordinate, which commutes with every rotation (rotation-equivariant,
   unlike a per-coordinate wavelet threshold).
3. :func:`arc_resample` — ``n_points`` samples uniformly spaced in arc length (chord length of
   the smoothed curve), which removes timing from the sample index; the sample times are kept to
   give the speed profile.
4. centring on the mean (translation is always removed), then the channels of
   :data:`CHANNELS` selected by a :class:`FeatureSpec`:

   - ``x, y, z``: the centred positions (rotated by the matcher for ``yaw``/``rotation``);
   - ``radius``: |p| (distance to the centroid), ``from_start``: |p − p₀|, ``from_end``: |p − p_M|;
   - ``turning``: angle (rad) between successive chords, ``speed``: ds/dt (L/s), both DHB-style
     bounded low-order invariants (Lee, Soloperto, Saveriano 2018);
   - ``height``: p_z and ``horizontal``: √(p_x² + p_y²) — invariant to rotations about the
     vertical only.

Robust standardisation (:func:`fit_standardisation`) divides every channel by a spread fitted on
the *training set* (one shared spread for x, y, z so that rotations stay rotations).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from trajsig.signature.errors import InputError

INVARIANCES = ("none", "yaw", "rotation")
FEATURE_SETS = ("position", "position+invariant", "invariant", "signature")
POSITION = ("x", "y", "z")
ROTATION_INVARIANT = ("radius", "from_start", "from_end", "turning", "speed")
YAW_INVARIANT = ("height", "horizontal")
CHANNELS = POSITION + ROTATION_INVARIANT + YAW_INVARIANT
DEFAULT_UP = (0.0, 1.0, 0.0)
"""Up direction assumed when a recording states none (+y: MSR Action3D, Auslan PowerGlove)."""


def parse_up(text: str | Sequence[float] | None) -> np.ndarray:
    """A unit up vector (3,) from ``"X Y Z"``/``"X,Y,Z"`` text or 3 numbers (None: :data:`DEFAULT_UP`).

    Raises
    ------
    InputError
        Not three finite numbers, or the zero vector.
    """
    if text is None or (isinstance(text, str) and not text.strip()):
        v = np.array(DEFAULT_UP)
    else:
        try:
            parts = text.replace(",", " ").split() if isinstance(text, str) else list(text)
            v = np.array([float(x) for x in parts], dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"up direction must be three numbers, got {text!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v != 0):
        raise InputError(f"up direction must be three finite numbers, not all 0, got {text!r}")
    v = v / np.max(np.abs(v))  # scaled first: |v| of (1e308, 1e308, 0) would overflow
    return v / float(np.linalg.norm(v))


def gravity_frame(up: np.ndarray) -> np.ndarray:
    """(3, 3) rotation R with R @ up = +z: the minimal rotation (Rodrigues), or a half-turn
    about x when ``up`` is −z."""
    u = parse_up(up)
    z = np.array([0.0, 0.0, 1.0])
    c = float(u @ z)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(u, z)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def smooth_positions(xyz: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing (standard deviation ``sigma`` samples, edges repeated) of the position
    vector along time, (N, 3) → (N, 3); ``sigma`` = 0 returns a copy. Rotation-equivariant."""
    x = np.asarray(xyz, dtype=np.float64)
    if sigma <= 0:
        return x.copy()
    return gaussian_filter1d(x, float(sigma), axis=0, mode="nearest")


def arc_resample(t: np.ndarray, xyz: np.ndarray, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """(t', p') at ``n_points`` samples uniformly spaced in chord length along ``xyz`` (N, 3);
    samples where the curve does not advance are merged. A curve of zero length keeps its
    samples' mean at every point and t' uniform."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xyz, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(s) > 1e-12 * max(s[-1], 1e-300)])
    if keep.sum() < 2:
        return np.linspace(t[0], t[-1], n_points), np.repeat(xyz.mean(axis=0, keepdims=True), n_points, 0)
    s, p, tk = s[keep], xyz[keep], t[keep]
    grid = np.linspace(0.0, s[-1], n_points)
    out = np.column_stack([np.interp(grid, s, p[:, c]) for c in range(3)])
    return np.interp(grid, s, tk), out


@dataclass(frozen=True)
class FeatureSpec:
    """How a recording becomes matching features (module docstring).

    Attributes
    ----------
    features : str
        One of :data:`FEATURE_SETS` except ``"signature"`` (handled by ``dtw_cost``).
    invariance : str
        ``"none"``, ``"yaw"`` (rotations about the vertical) or ``"rotation"`` (all rotations).
    n_points : int
        Arc-length samples per recording (0: as many as valid samples).
    smooth : float
        Gaussian smoothing of the position vector, standard deviation in samples (0: none).
    vertical_weight : float
        DTW weight of z relative to x, y (must be 1 for ``rotation``, which has no vertical).
    invariant_weight : float
        DTW weight of each invariant channel relative to x, y (after standardisation).
    """

    features: str = "position"
    invariance: str = "yaw"
    n_points: int = 0
    smooth: float = 0.0
    vertical_weight: float = 1.0
    invariant_weight: float = 0.25

    def __post_init__(self) -> None:
        if self.features not in FEATURE_SETS or self.features == "signature":
            raise InputError(f"motion features must be one of position, position+invariant, invariant; "
                             f"got {self.features!r}")
        if self.invariance not in INVARIANCES:
            raise InputError(f"invariance must be one of {', '.join(INVARIANCES)}, got {self.invariance!r}")
        if int(self.n_points) != self.n_points or self.n_points < 0 or self.n_points == 1:
            raise InputError(f"n_points must be 0 or at least 2, got {self.n_points!r}")
        if not (math.isfinite(self.smooth) and self.smooth >= 0):
            raise InputError(f"smooth must be a non-negative number of samples, got {self.smooth!r}")
        for name in ("vertical_weight", "invariant_weight"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be positive, got {v!r}")
        if self.invariance == "rotation" and self.vertical_weight != 1.0:
            raise InputError("vertical_weight needs a vertical: not available with invariance rotation")

    def to_dict(self) -> dict[str, object]:
        """JSON-serialisable fields (inverse: ``FeatureSpec(**d)``)."""
        return {"features": self.features, "invariance": self.invariance, "n_points": int(self.n_points),
                "smooth": float(self.smooth), "vertical_weight": float(self.vertical_weight),
                "invariant_weight": float(self.invariant_weight)}

    def weights(self) -> np.ndarray:
        """(C,) DTW channel weights: x, y 1, z ``vertical_weight``, invariants ``invariant_weight``."""
        head = [1.0, 1.0, self.vertical_weight] if self.n_rotated else []
        return np.array(head + [self.invariant_weight] * (len(self.channels) - self.n_rotated))

    @property
    def channels(self) -> tuple[str, ...]:
        """Channel names, positions first (the matcher rotates the first three)."""
        inv = ROTATION_INVARIANT + (YAW_INVARIANT if self.invariance != "rotation" else ())
        if self.features == "position":
            return POSITION
        if self.features == "invariant":
            return inv
        return POSITION + inv

    @property
    def n_rotated(self) -> int:
        """Number of leading channels a rotation acts on (3 with positions, else 0)."""
        return 3 if self.features != "invariant" else 0


def motion_channels(t: np.ndarray, xyz: np.ndarray, up: np.ndarray | Sequence[float] | None,
                    spec: FeatureSpec) -> np.ndarray:
    """Unstandardised features (M, C) of one recording (channels ``spec.channels``).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    xyz : ndarray, shape (N, 3)
        Positions (L); rows with a NaN are lost samples and dropped.
    up : array-like, shape (3,), or None
        The recording's up direction (None: :data:`DEFAULT_UP`).
    spec : FeatureSpec

    Raises
    ------
    InputError
        Fewer than 2 valid samples.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(xyz, dtype=np.float64)
    ok = np.all(np.isfinite(x), axis=1) & np.isfinite(t)
    if ok.sum() < 2:
        raise InputError(f"a recording needs at least 2 valid samples, has {int(ok.sum())}")
    t, x = t[ok], x[ok] @ gravity_frame(up).T
    x = smooth_positions(x, spec.smooth)
    n = spec.n_points or x.shape[0]
    ts, p = arc_resample(t, x, n)
    p = p - p.mean(axis=0)
    cols = {"x": p[:, 0], "y": p[:, 1], "z": p[:, 2]}
    names = spec.channels
    if len(names) > 3 or spec.features == "invariant":
        cols.update(_invariants(ts, p))
    return np.column_stack([cols[c] for c in names])


def _invariants(ts: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
    """The invariant channels of a centred, arc-resampled curve p (M, 3) with times ts (M,)."""
    chord = np.diff(p, axis=0)
    ds = np.linalg.norm(chord, axis=1)
    dt = np.diff(ts)
    speed = np.divide(ds, dt, out=np.zeros_like(ds), where=dt > 0)
    speed = np.concatenate([speed[:1], 0.5 * (speed[:-1] + speed[1:]), speed[-1:]])
    u = chord / np.maximum(ds, 1e-300)[:, None]
    cosang = np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0)
    turn = np.arccos(cosang) if cosang.size else np.zeros(0)
    turning = np.concatenate([turn[:1], turn, turn[-1:]]) if turn.size else np.zeros(p.shape[0])
    return {
        "radius": np.linalg.norm(p, axis=1), "from_start": np.linalg.norm(p - p[0], axis=1),
        "from_end": np.linalg.norm(p - p[-1], axis=1), "turning": turning, "speed": speed,
        "height": p[:, 2], "horizontal": np.hypot(p[:, 0], p[:, 1]),
    }


def fit_standardisation(features: Sequence[np.ndarray], n_rotated: int) -> np.ndarray:
    """(C,) robust spreads of the training features: 1.4826 · MAD of each channel's pooled values
    (the first ``n_rotated`` channels share one spread, pooled over them, so a rotation of the
    positions stays a rotation); a zero spread falls back to the standard deviation, then to 1."""
    if not features:
        raise InputError("standardisation needs at least one training recording")
    x = np.concatenate(features, axis=0)
    groups = ([list(range(n_rotated))] if n_rotated else []) + [[c] for c in range(n_rotated, x.shape[1])]
    out = np.ones(x.shape[1])
    for g in groups:
        v = x[:, g].reshape(-1)
        v = v[np.isfinite(v)]
        if v.size == 0:
            continue
        s = 1.4826 * float(np.median(np.abs(v - np.median(v))))
        if not s > 0:
            s = float(np.std(v))
        out[g] = s if s > 0 else 1.0
    return out
