"""Named per-frame record schema of stereo tracking (no positional tuples).

A :class:`FrameRecord` is what the session keeps per stereo pair (a few scalars, so memory is
O(N) numbers); :class:`RecordTable` accumulates them column by column and hands them back as
named (N,) arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from trajsig.capture.status import TrackStatus


@dataclass(frozen=True)
class FrameRecord:
    """One stereo pair's tracking result.

    Attributes:
        t: time (s); frame: frame index.
        u_left, v_left, u_right, v_right: per-view hand centre (distorted px), NaN when lost.
        conf_left, conf_right: per-view confidence (0..1).
        area_left, area_right: per-view segmented hand area (px²).
        radius_left, radius_right: per-view palm radius (px; the distance-transform maximum),
            NaN when unknown.
        status: :class:`TrackStatus` of the pair.
    """

    t: float
    frame: int
    u_left: float
    v_left: float
    u_right: float
    v_right: float
    conf_left: float
    conf_right: float
    area_left: float
    area_right: float
    radius_left: float
    radius_right: float
    status: TrackStatus


#: Column names of :class:`FrameRecord`, in order.
RECORD_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(FrameRecord))


class RecordTable:
    """Table of :class:`FrameRecord` rows (appended in frame order; a row may be replaced, e.g.
    by a backward pass), read back as named columns."""

    def __init__(self) -> None:
        self._cols: dict[str, list[float]] = {k: [] for k in RECORD_FIELDS}

    def __len__(self) -> int:
        return len(self._cols["t"])

    def add(self, rec: FrameRecord) -> None:
        """Append one row."""
        for k in RECORD_FIELDS:
            self._cols[k].append(float(getattr(rec, k)))

    def replace(self, row: int, rec: FrameRecord) -> None:
        """Replace row ``row`` (0-based, must exist) by ``rec``."""
        if not 0 <= row < len(self):
            raise IndexError(f"no row {row} in a table of {len(self)}")
        for k in RECORD_FIELDS:
            self._cols[k][row] = float(getattr(rec, k))

    def column(self, name: str) -> np.ndarray:
        """(N,) float64 copy of column ``name`` (one of :data:`RECORD_FIELDS`)."""
        return np.array(self._cols[name], dtype=np.float64)

    def uv(self, view: str) -> np.ndarray:
        """(N, 2) centres of ``view`` ("left" or "right"), distorted px."""
        return np.column_stack([self.column(f"u_{view}"), self.column(f"v_{view}")]).reshape(-1, 2)
