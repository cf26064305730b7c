"""Sign-like 3-D hand paths with human (minimum-jerk) timing.

A path is a smooth geometric curve (figure-eight, loop, letter strokes) placed about 1 m in front
of the rig; time along it follows the minimum-jerk profile of Flash & Hogan (1985):
s(τ) = L (10τ³ − 15τ⁴ + 6τ⁵), τ = t / T, so the hand starts and ends at rest with a bell-shaped
speed profile. Lengths are metres, times seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.capture.errors import CaptureError


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Normalised minimum-jerk position profile 10τ³ − 15τ⁴ + 6τ⁵ for τ in [0, 1] (clipped)."""
    x = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)


def minimum_jerk_via_points(via: np.ndarray, durations: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Piecewise minimum-jerk motion through via points, at rest at each via point.

    Args:
        via: (K, 3) via points.
        durations: (K-1,) segment durations in seconds (> 0).
        t: (N,) query times in seconds (clipped to [0, sum(durations)]).

    Returns:
        (N, 3) positions.
    """
    via = np.asarray(via, dtype=np.float64)
    d = np.asarray(durations, dtype=np.float64).reshape(-1)
    if via.ndim != 2 or via.shape[0] < 2 or d.size != via.shape[0] - 1 or np.any(d <= 0):
        raise CaptureError("via points must be (K>=2, 3) with K-1 positive durations")
    edges = np.concatenate([[0.0], np.cumsum(d)])
    tq = np.clip(np.asarray(t, dtype=np.float64), 0.0, edges[-1])
    k = np.clip(np.searchsorted(edges, tq, side="right") - 1, 0, d.size - 1)
    s = minimum_jerk((tq - edges[k]) / d[k])[:, None]
    return via[k] + (via[k + 1] - via[k]) * s


# --- unit-size planar curve shapes u in [0, 1] -> (x, y) roughly in [-0.5, 0.5] -------------------

def _figure_eight(u: np.ndarray) -> np.ndarray:
    a = 2 * np.pi * u
    return np.column_stack([0.5 * np.sin(a), 0.35 * np.sin(2 * a)])


def _loop(u: np.ndarray) -> np.ndarray:
    a = 2 * np.pi * 1.25 * u
    r = 0.3 + 0.2 * u
    return np.column_stack([r * np.cos(a) - 0.3 * u, r * np.sin(a)])


def _letter_s(u: np.ndarray) -> np.ndarray:
    # Two opposite arcs joined smoothly: a sideways sine traced top to bottom.
    return np.column_stack([-0.3 * np.sin(2 * np.pi * u) * (0.6 + 0.4 * np.cos(np.pi * u) ** 2), 0.5 - u])


def _letter_w(u: np.ndarray) -> np.ndarray:
    # Smoothed zig-zag: x goes left to right, y follows a rounded W.
    return np.column_stack([u - 0.5, 0.25 * np.cos(4 * np.pi * u)])


def _spiral(u: np.ndarray) -> np.ndarray:
    a = 2 * np.pi * 2.0 * u
    r = 0.1 + 0.35 * u
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


SHAPES = {"figure8": _figure_eight, "loop": _loop, "s": _letter_s, "w": _letter_w, "spiral": _spiral}


@dataclass(frozen=True)
class HandPath:
    """A sign-like 3-D path with minimum-jerk timing.

    Attributes:
        shape: one of :data:`SHAPES`.
        center: (3,) path centre in the world (left camera) frame, metres.
        extent: overall size in metres (15–30 cm for a sign).
        depth_amplitude: peak-to-peak depth (z) excursion in metres along the path.
        tilt_deg: rotation of the curve plane about the x axis, degrees.
        roll_deg: rotation of the curve in its plane, degrees.
        duration: duration of the whole sign in seconds.
        n_strokes: the path is signed as this many strokes of equal arc length, each with its own
            minimum-jerk profile (the hand slows down, nearly stopping, between strokes).
    """

    shape: str = "figure8"
    center: tuple[float, float, float] = (0.1, 0.0, 1.0)
    extent: float = 0.25
    depth_amplitude: float = 0.08
    tilt_deg: float = 15.0
    roll_deg: float = 0.0
    duration: float = 5.0
    n_strokes: int = 3

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise CaptureError(f"unknown path shape {self.shape!r} (choose from {', '.join(SHAPES)})")
        if not (self.extent > 0 and self.duration > 0):
            raise CaptureError("path extent and duration must be positive")
        if self.n_strokes < 1:
            raise CaptureError("n_strokes must be >= 1")

    def curve(self, u: np.ndarray) -> np.ndarray:
        """(N, 3) geometric curve at parameters u in [0, 1] (not time-parametrised)."""
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        xy = SHAPES[self.shape](u) * self.extent
        z = 0.5 * self.depth_amplitude * np.sin(2 * np.pi * u + 0.7)
        p = np.column_stack([xy, z])
        r = np.deg2rad(self.roll_deg)
        rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
        a = np.deg2rad(self.tilt_deg)
        rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        return p @ (rx @ rz).T + np.asarray(self.center, dtype=np.float64)

    def positions(self, t: np.ndarray) -> np.ndarray:
        """(N, 3) positions at times t (s): minimum-jerk timing along the arc length."""
        u_dense = np.linspace(0.0, 1.0, 4001)
        c = self.curve(u_dense)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
        n = self.n_strokes
        x = np.clip(np.asarray(t, dtype=np.float64) / self.duration, 0.0, 1.0) * n
        k = np.minimum(np.floor(x), n - 1)
        target = (k + minimum_jerk(x - k)) / n * s[-1]
        u = np.interp(target, s, u_dense)
        return self.curve(u)

    def sample(self, n_frames: int, fps: float = 25.0, lead_in: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Frame times (n,) = k / fps and positions (n, 3); the stroke starts after ``lead_in`` s."""
        if n_frames < 1 or fps <= 0:
            raise CaptureError("n_frames must be >= 1 and fps > 0")
        t = np.arange(n_frames) / fps
        return t, self.positions(t - lead_in)
