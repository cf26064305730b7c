"""Trajectory files: CSV (``t,x,y,z`` then optional columns) and NPZ (no pickles).

CSV contract (docs/formats.md): header first, one row per sample, lost samples keep
their row with empty ``x,y,z`` (read as NaN). An optional ``valid`` column of 0/1 is honoured
on reading (a row with ``valid=0`` is lost whatever its coordinates) and written on output.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
from trajsig.signature.csv_io import numeric_csv_bytes, read_numeric_csv, write_numeric_csv
from trajsig.signature.errors import FileFormatError
from trajsig.signature.limits import MAX_ABS_VALUE, max_bytes, regular_file
from trajsig.signature.npz_io import NpzSchema, load_npz, real_array, real_vector
from trajsig.signature.trajectory import Trajectory

from trajsig._fileio import atomic_path

REQUIRED = ("t", "x", "y", "z")
MIN_DT = 1e-9
"""Smallest time step (s) a trajectory file may have: finer steps cannot be resolved next to
the times' magnitude (the estimators' divided differences lose every digit)."""


def read_text_file(path: str | os.PathLike[str], what: str = "file") -> str:
    """The UTF-8 text of ``path`` (a leading byte-order mark dropped); :class:`FileFormatError`
    naming it (and ``what`` it should be) when it is missing, not a regular file (a FIFO would
    block, ``/dev/zero`` never ends), larger than the byte limit, or not UTF-8."""
    p = regular_file(path, what)
    size = p.stat().st_size
    if size > max_bytes():
        raise FileFormatError(f"{p}: {size} bytes exceed the input limit of {max_bytes()} (set "
                              f"TRAJSIG_MAX_BYTES to raise it; see docs/safety.md)")
    try:
        return p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise FileFormatError(f"{p}: not a UTF-8 text {what}") from None
    except OSError as e:
        sep = "" if what == "file" else f" {what}"
        raise FileFormatError(f"{p}: cannot read{sep}: {e.strerror or type(e).__name__}") from None


def read_csv_table(path: str | os.PathLike[str], required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into ``{column: (N,) float64}`` (vectorised; see
    :func:`trajsig.signature.csv_io.read_numeric_csv` for the rules and errors)."""
    return read_numeric_csv(path, required)


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def check_times(t: np.ndarray, source: str, row_offset: int = 2, what: str = "row") -> None:
    """The one check of a file's sample times: finite, within ±1e15, strictly increasing, steps
    of at least :data:`MIN_DT` s. ``row_offset``: the line of sample 0 (2 in a CSV)."""
    if t.size == 0:
        raise FileFormatError(f"{source}: no samples")
    bad = ~np.isfinite(t)
    if bad.any():
        raise FileFormatError(f"{source}: {what} {_first_bad(bad) + row_offset}: t is empty or not finite")
    big = np.abs(t) > MAX_ABS_VALUE
    if big.any():
        raise FileFormatError(f"{source}: {what} {_first_bad(big) + row_offset}: t beyond "
                              f"±{MAX_ABS_VALUE:g} s (t must be in seconds)")
    if t.size > 1:
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise FileFormatError(f"{source}: t is not strictly increasing at {what} "
                                  f"{_first_bad(dt <= 0) + row_offset + 1}")
        tiny = dt < max(MIN_DT, 1e-12 * float(np.max(np.abs(t))))
        if tiny.any():
            k = _first_bad(tiny)
            raise FileFormatError(f"{source}: {what} {k + row_offset + 1}: time step {float(dt[k]):.3g} s "
                                  f"is too small to resolve (t must be in seconds, steps >= {MIN_DT:g} s)")


def check_values(name: str, a: np.ndarray, source: str, row_offset: int = 2,
                 what: str = "row") -> None:
    """Refuse ±inf and magnitudes beyond ±1e15 in a value column (NaN = missing is fine)."""
    bad = np.abs(a) > MAX_ABS_VALUE  # ±inf too; NaN compares False
    if bad.any():
        k = _first_bad(bad.reshape(len(a), -1).any(axis=1)) if a.ndim > 1 else _first_bad(bad)
        raise FileFormatError(f"{source}: {what} {k + row_offset}: {name} is infinite or beyond "
                              f"±{MAX_ABS_VALUE:g} (rescale the data; empty cells mark missing values)")


def read_trajectory_csv(path: str | os.PathLike[str]) -> Trajectory:
    """Read a trajectory CSV; lost samples come back as NaN rows."""
    table = read_csv_table(path, REQUIRED)
    t = table.pop("t")
    check_times(t, str(path), what="line")
    xyz = np.column_stack([table.pop("x"), table.pop("y"), table.pop("z")])
    check_values("x,y,z", xyz, str(path), what="line")
    for name, col in table.items():
        check_values(name, col, str(path), what="line")
    valid = table.pop("valid", None)
    if valid is not None:
        xyz[~(valid > 0.5)] = np.nan
    try:
        return Trajectory(t, xyz, table)
    except ValueError as e:
        raise FileFormatError(f"{path}: {e}") from None


def _csv_parts(traj: Trajectory) -> tuple[list[str], list[np.ndarray], dict[str, np.ndarray]]:
    names = ["t", "x", "y", "z", *[c for c in traj.columns if c != "valid"]]
    cols = [traj.t, traj.xyz[:, 0], traj.xyz[:, 1], traj.xyz[:, 2]]
    cols += [traj.columns[c] for c in names[4:]]
    return names, cols, {"valid": traj.valid}


def trajectory_csv_text(traj: Trajectory) -> str:
    """The CSV text of a trajectory (shortest round-trip floats, empty cells for NaN, then a 0/1
    ``valid`` column)."""
    return numeric_csv_bytes(*_csv_parts(traj)).decode("utf-8")


def write_trajectory_csv(traj: Trajectory, path: str | os.PathLike[str]) -> None:
    """Write a trajectory CSV atomically (vectorised)."""
    write_numeric_csv(path, *_csv_parts(traj))


def write_trajectory_npz(traj: Trajectory, path: str | os.PathLike[str]) -> None:
    """Write ``t``, ``xyz`` and each extra column as ``col_<name>`` (no object arrays)."""
    arrays = {"t": traj.t, "xyz": traj.xyz}
    arrays.update({f"col_{k}": v for k, v in traj.columns.items()})
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


TRAJECTORY_NPZ_SCHEMA = NpzSchema(
    "trajectory NPZ",
    required={"t": real_vector(), "xyz": real_array(ndim=2, cols=3)},
    prefixes={"col_": real_vector()},
)
"""Every field of a trajectory NPZ with its type and shape (the one place they are checked)."""


def read_trajectory_npz(path: str | os.PathLike[str]) -> Trajectory:
    """Read a trajectory NPZ written by :func:`write_trajectory_npz` (never unpickles)."""
    z = load_npz(path, TRAJECTORY_NPZ_SCHEMA)
    t, xyz = z.pop("t").astype(np.float64), z.pop("xyz").astype(np.float64)
    if xyz.shape[0] != t.shape[0]:
        raise FileFormatError(f"{path}: xyz has {xyz.shape[0]} rows for {t.shape[0]} times")
    check_times(t, str(path), row_offset=0, what="sample")
    check_values("xyz", xyz, str(path), row_offset=0, what="sample")
    cols = {k[4:]: v.astype(np.float64) for k, v in z.items()}
    try:
        return Trajectory(t, xyz, cols)
    except ValueError as e:
        raise FileFormatError(f"{path}: {e}") from None


def _is_binary(path: Path, n: int = 4096) -> bool:
    """True if the first ``n`` bytes of an existing file hold a NUL byte or are not UTF-8 text."""
    try:
        with path.open("rb") as f:
            head = f.read(n)
    except OSError:
        return False
    if b"\0" in head:
        return True
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        return e.start < len(head) - 4  # not just a character cut at the end of the block
    return False


def load_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """Read a trajectory from ``.csv`` or ``.npz`` (chosen by extension); a binary file that is
    not an NPZ (a video, an image) is reported as not a trajectory CSV/NPZ."""
    p = Path(path)
    if p.suffix.lower() == ".npz":
        return read_trajectory_npz(p)
    if p.is_file() and _is_binary(p):
        if zipfile.is_zipfile(p):
            return read_trajectory_npz(p)
        raise FileFormatError(f"{p}: not a trajectory CSV/NPZ (binary content"
                              f"{'' if p.suffix.lower() == '.csv' else ', e.g. a video or an image'})")
    return read_trajectory_csv(p)


def save_trajectory(traj: Trajectory, path: str | os.PathLike[str]) -> None:
    """Write a trajectory as ``.csv`` or ``.npz`` (chosen by extension), atomically."""
    if Path(path).suffix.lower() == ".npz":
        write_trajectory_npz(traj, path)
    else:
        write_trajectory_csv(traj, path)
