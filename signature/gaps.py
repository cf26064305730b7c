"""Gap policy: fill short NaN gaps, split at long ones, merge stops; the one valid-runs helper.

- Runs of up to ``max_gap`` lost samples strictly inside the trajectory are filled by PCHIP in
  time (shape-preserving, no overshoot) from all valid samples, and marked in a ``filled``
  column (1.0 = filled, 0.0 = measured).
- Longer runs split the trajectory into segments; leading and trailing lost samples are
  dropped (never extrapolated).
- Consecutive samples closer than ε to the first sample of their run are merged into one
  (position = mean of the run, time = the run's first time), with an index map and dwell times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.trajectory import Trajectory

FILLED = "filled"


def true_runs(mask: np.ndarray) -> np.ndarray:
    """The runs of True in a boolean mask: the one valid-runs helper of the project.

    Parameters
    ----------
    mask : (N,) bool
        For example ``traj.valid`` (runs of valid samples) or ``~traj.valid`` (gaps).

    Returns
    -------
    (k, 2) int64
        ``[start, stop)`` index pairs in increasing order (empty (0, 2) when there is none).
    """
    v = np.concatenate([[False], np.asarray(mask, dtype=bool).reshape(-1), [False]])
    d = np.diff(v.astype(np.int8))
    return np.column_stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)]).astype(np.int64)


def fill_short_gaps(traj: Trajectory, max_gap: int = 3) -> Trajectory:
    """Fill interior runs of at most ``max_gap`` lost samples by PCHIP in time.

    Returns a trajectory with the same samples and a ``filled`` column (an existing one is
    kept and extended). Longer gaps and lost samples at either end stay NaN.
    """
    if max_gap < 0:
        raise InputError(f"max_gap must be >= 0, got {max_gap}")
    valid = traj.valid
    prev = traj.columns.get(FILLED)
    filled = np.zeros(len(traj)) if prev is None else np.array(prev, dtype=np.float64)
    runs = true_runs(~valid)
    n = len(traj)
    runs = runs[(runs[:, 0] > 0) & (runs[:, 1] < n) & (runs[:, 1] - runs[:, 0] <= max_gap)]
    if runs.size == 0 or np.count_nonzero(valid) < 2:
        return traj.with_columns(**{FILLED: filled})
    idx = np.concatenate([np.arange(a, b) for a, b in runs])
    from scipy.interpolate import PchipInterpolator  # here: scipy.interpolate costs ~0.3 s to import

    interp = PchipInterpolator(traj.t[valid], traj.xyz[valid], axis=0, extrapolate=False)
    xyz = np.array(traj.xyz)
    xyz[idx] = interp(traj.t[idx])
    filled[idx] = 1.0
    return traj.with_xyz(xyz, **{FILLED: filled})


@dataclass(frozen=True, eq=False)
class Segment:
    """A contiguous run of valid samples: ``traj`` = source samples ``start:stop``."""

    traj: Trajectory
    start: int
    stop: int


def split_segments(traj: Trajectory, max_gap: int = 3, min_samples: int = 1) -> list[Segment]:
    """Fill short gaps, then cut at the remaining lost samples.

    Args:
        traj: the source trajectory (N samples).
        max_gap: longest run of lost samples that is filled instead of splitting.
        min_samples: segments with fewer valid samples are dropped.

    Returns:
        Segments in time order; each has only valid samples and a ``filled`` column.
    """
    filled = fill_short_gaps(traj, max_gap)
    return [Segment(filled.slice(int(a), int(b)), int(a), int(b))
            for a, b in true_runs(filled.valid) if b - a >= min_samples]


@dataclass(frozen=True, eq=False)
class Merged:
    """Result of :func:`merge_stationary`.

    Attributes:
        traj: merged trajectory (M samples; columns averaged over each run).
        index_map: (N,) int, merged sample index of every source sample.
        first: (M,) int, source index of each merged sample's first sample.
        dwell: (M,) s, time from the first to the last source sample of each run (0 = single).
    """

    traj: Trajectory
    index_map: np.ndarray
    first: np.ndarray
    dwell: np.ndarray


def merge_stationary(traj: Trajectory, eps: float) -> Merged:
    """Merge consecutive samples closer than ``eps`` (L) to the first sample of their run.

    The trajectory must have no lost samples (split or fill first).
    """
    if not np.all(traj.valid):
        raise InputError("merge_stationary needs a trajectory without lost samples")
    if not eps >= 0:
        raise InputError(f"merge distance must be >= 0, got {eps}")
    xyz = traj.xyz
    n = len(traj)
    index_map = np.empty(n, dtype=np.int64)
    anchor = 0
    k = 0
    index_map[0] = 0
    if n > 1 and eps > 0:
        # quick exit: no consecutive pair is close, so no run can form
        step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        if np.all(step >= eps):
            index_map = np.arange(n)
        else:
            for i in range(1, n):
                if np.linalg.norm(xyz[i] - xyz[anchor]) >= eps:
                    k += 1
                    anchor = i
                index_map[i] = k
    else:
        index_map = np.arange(n)
    m = int(index_map[-1]) + 1
    counts = np.bincount(index_map, minlength=m)
    first = np.flatnonzero(np.diff(np.concatenate([[-1], index_map])) != 0)
    last = np.concatenate([first[1:], [n]]) - 1

    def mean(a: np.ndarray) -> np.ndarray:
        s = np.zeros((m, *a.shape[1:]))
        np.add.at(s, index_map, a)
        return s / counts.reshape((m,) + (1,) * (a.ndim - 1))

    cols = {name: mean(v) for name, v in traj.columns.items()}
    merged = Trajectory(traj.t[first], mean(xyz), cols)
    return Merged(merged, index_map, first, traj.t[last] - traj.t[first])
