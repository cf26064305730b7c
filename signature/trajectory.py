"""The trajectory type that flows between every stage.

A :class:`Trajectory` is an immutable sequence of timestamped 3-D samples. Lost samples (for
example frames in which the hand was not tracked) keep their place with ``NaN`` coordinates:
they are marked, never invented.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from trajsig.signature.errors import InputError


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Timestamped 3-D samples.

    Attributes:
        t: (N,) sample times in seconds, strictly increasing.
        xyz: (N, 3) positions in the world frame (length unit of the rig, metres by default);
            a row of NaN marks a lost sample.
        columns: optional extra per-sample columns, each (N,) float64 (for example ``frame``,
            ``reproj_err_px``, ``epipolar_err_px``, ``filled``). Order is preserved on output.
    """

    t: np.ndarray
    xyz: np.ndarray
    columns: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = _frozen(self.t).reshape(-1)
        xyz = _frozen(self.xyz)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise InputError(f"trajectory positions must have shape (N, 3), got {xyz.shape}")
        if xyz.shape[0] != t.shape[0]:
            raise InputError(
                f"trajectory has {t.shape[0]} times but {xyz.shape[0]} positions"
            )
        if not np.all(np.isfinite(t)):
            raise InputError("trajectory times must all be finite")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise InputError(
                f"trajectory times must be strictly increasing (t[{k}]={t[k]:g}, "
                f"t[{k + 1}]={t[k + 1]:g})"
            )
        # A sample is either fully present or fully lost. (Column by column: a reduction along
        # the 3-wide axis costs ~40x more per element than the elementwise ops.)
        fin = np.isfinite(xyz)
        if not fin.all():
            whole = fin[:, 0] & fin[:, 1] & fin[:, 2]
            if np.any((fin[:, 0] | fin[:, 1] | fin[:, 2]) & ~whole):
                xyz = xyz.copy()
                xyz[~whole] = np.nan
                xyz.setflags(write=False)
        cols: dict[str, np.ndarray] = {}
        for name, values in self.columns.items():
            if name in ("t", "x", "y", "z"):
                raise InputError(f"extra column name {name!r} is reserved")
            v = _frozen(values).reshape(-1)
            if v.shape[0] != t.shape[0]:
                raise InputError(
                    f"column {name!r} has {v.shape[0]} values for {t.shape[0]} samples"
                )
            cols[name] = v
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "columns", MappingProxyType(cols))

    # --- derived views ---------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def valid(self) -> np.ndarray:
        """(N,) bool: True where the sample has finite coordinates."""
        return np.all(np.isfinite(self.xyz), axis=1)

    @property
    def n_valid(self) -> int:
        """Number of valid (non-lost) samples."""
        return int(np.count_nonzero(self.valid))

    def arc_length(self) -> float:
        """Total polyline length over consecutive valid samples (gaps are not bridged)."""
        d = np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)
        return float(np.nansum(d))

    # --- constructors of related trajectories ----------------------------------------
    def with_xyz(self, xyz: np.ndarray, **columns: np.ndarray) -> Trajectory:
        """Same times and columns, new positions; ``columns`` adds or replaces columns."""
        return Trajectory(self.t, xyz, {**self.columns, **columns})

    def with_columns(self, **columns: np.ndarray) -> Trajectory:
        """Same samples with added or replaced extra columns."""
        return Trajectory(self.t, self.xyz, {**self.columns, **columns})

    def slice(self, start: int, stop: int) -> Trajectory:
        """Samples ``start:stop`` (Python slice semantics)."""
        return Trajectory(
            self.t[start:stop],
            self.xyz[start:stop],
            {k: v[start:stop] for k, v in self.columns.items()},
        )

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> Trajectory:
        """Rigidly moved copy: x' = R x + T (R (3, 3), T (3,))."""
        r = np.asarray(rotation, dtype=np.float64)
        tr = np.asarray(translation, dtype=np.float64).reshape(3)
        return self.with_xyz(self.xyz @ r.T + tr)

    @classmethod
    def from_positions(cls, xyz: np.ndarray, rate_hz: float = 25.0) -> Trajectory:
        """Trajectory sampled at a constant rate, t = k / rate_hz."""
        xyz = np.asarray(xyz, dtype=np.float64)
        if rate_hz <= 0:
            raise InputError("sample rate must be positive")
        return cls(np.arange(xyz.shape[0]) / rate_hz, xyz)
