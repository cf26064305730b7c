"""Channel scaling of the GMM rows of a class model: y = asinh(x / x₀) per signature channel
(Wu & Li 2010, Section 3.2; step 7 of :mod:`trajsig.signature.classes.class_model`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import CHANNELS

SIG_CHANNELS = (*CHANNELS, "speed")
"""The five modelled signature channels, in row order after ``time``."""
SCALE_FLOOR = 0.01


def read_only(a: Any) -> np.ndarray:
    """A read-only float64 copy of ``a``."""
    arr = np.array(a, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr

# --------------------------------------------------------------------------------------------
# channel scaling
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AsinhScaling:
    """y = asinh(x / x0) per signature channel (κ, κ_s, τ, τ_s, speed); x0 (5,) > 0."""

    x0: np.ndarray

    def __post_init__(self) -> None:
        x0 = read_only(self.x0).reshape(-1)
        if x0.shape != (len(SIG_CHANNELS),) or not np.all(np.isfinite(x0)) or np.any(x0 <= 0):
            raise InputError(f"channel scaling needs {len(SIG_CHANNELS)} finite positive scales")
        object.__setattr__(self, "x0", x0)

    def forward(self, x: np.ndarray) -> np.ndarray:
        """(M, 5) channel values → (M, 5) scaled values."""
        return np.arcsinh(np.asarray(x, dtype=np.float64) / self.x0)

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """(..., 5) scaled values → channel values."""
        return np.sinh(np.asarray(y, dtype=np.float64)) * self.x0

    def log_jacobian(self, x: np.ndarray) -> np.ndarray:
        """(M,) log |det dy/dx| of the map at each row (to compare densities across scalings)."""
        x = np.asarray(x, dtype=np.float64)
        return -np.sum(np.log(self.x0) + 0.5 * np.log1p((x / self.x0) ** 2), axis=-1)

    @classmethod
    def fit(cls, values: np.ndarray, imputed: np.ndarray | None = None,
            floor: float = SCALE_FLOOR) -> AsinhScaling:
        """Scales from training rows (M, 5): x0 = median |x| per channel over finite rows
        (rows flagged ``imputed`` (M,) excluded for τ and τ_s), floored at ``floor`` times the
        dimensionally matching power of the curvature scale (τ: x0_κ; κ_s, τ_s: x0_κ²) so a
        channel that is zero up to rounding (κ_s on a circle) is not blown up to O(1) noise; a
        channel without any scale gets x0 = 1."""
        v = np.abs(np.asarray(values, dtype=np.float64))
        x0 = np.zeros(len(SIG_CHANNELS))
        for c in range(len(SIG_CHANNELS)):
            col = v[:, c]
            if imputed is not None and SIG_CHANNELS[c] in ("tau", "tau_s"):
                col = col[~imputed]
            col = col[np.isfinite(col)]
            x0[c] = float(np.median(col)) if col.size else 0.0
        k0 = x0[0] if x0[0] > 0 else 1.0
        x0[0] = k0
        x0[1] = max(x0[1], floor * k0**2)
        x0[2] = max(x0[2], floor * k0)
        x0[3] = max(x0[3], floor * k0**2)
        if not x0[4] > 0:
            x0[4] = 1.0
        return cls(x0)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "asinh", "x0": [float(v) for v in self.x0]}


