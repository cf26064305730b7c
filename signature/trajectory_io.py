"""Trajectory files: CSV (``t,x,y,z`` then optional columns) and NPZ (no pickles).

CSV contract (shared/design/CONTRACTS.md): header first, one row per sample, lost samples keep
their row with empty ``x,y,z`` (read as NaN). An optional ``valid`` column of 0/1 is honoured
on reading (a row with ``valid=0`` is lost whatever its coordinates) and written on output.
"""

from __future__ import annotations

import csv
import io
import os
import zipfile
from pathlib import Path

import numpy as np
from trajsig.signature.atomic import atomic_path, atomic_write_text
from trajsig.signature.errors import FileFormatError
from trajsig.signature.trajectory import Trajectory

REQUIRED = ("t", "x", "y", "z")
INTEGER_COLUMNS = ("frame", "status")
"""Columns written as integers in CSV (source frame index, tracking status code)."""


def _parse_float(text: str, path: Path, line: int, name: str) -> float:
    s = text.strip()
    if s == "" or s.lower() == "nan":
        return float("nan")
    try:
        return float(s)
    except ValueError:
        raise FileFormatError(
            f"{path}: line {line}: column {name!r} is not a number: {s[:40]!r}"
        ) from None


def read_text_file(path: str | os.PathLike[str], what: str = "file") -> str:
    """The UTF-8 text of ``path``; :class:`FileFormatError` naming it (and ``what`` it should be)
    when it is missing or unreadable."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such {what}") from None
    except (OSError, UnicodeDecodeError) as e:
        sep = "" if what == "file" else f" {what}"
        raise FileFormatError(f"{p}: cannot read{sep}: {e}") from None


def read_csv_table(path: str | os.PathLike[str], required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into ``{column: (N,) float64}``.

    Empty cells read as NaN. Raises :class:`FileFormatError` naming the file and line for a
    missing header, missing required columns, ragged rows or non-numeric cells.
    """
    p = Path(path)
    text = read_text_file(p)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise FileFormatError(f"{p}: empty file, expected a header with {','.join(required)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise FileFormatError(
            f"{p}: header lacks column(s) {','.join(missing)} "
            f"(expected a header starting {','.join(required)}, got {','.join(header)[:80]!r})"
        )
    if len(set(header)) != len(header):
        raise FileFormatError(f"{p}: duplicate column names in header")
    data = np.empty((len(rows) - 1, len(header)), dtype=np.float64)
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise FileFormatError(
                f"{p}: line {i + 2}: {len(row)} fields, header has {len(header)}"
            )
        for j, cell in enumerate(row):
            data[i, j] = _parse_float(cell, p, i + 2, header[j])
    return {name: data[:, j] for j, name in enumerate(header)}


def read_trajectory_csv(path: str | os.PathLike[str]) -> Trajectory:
    """Read a trajectory CSV; lost samples come back as NaN rows."""
    table = read_csv_table(path, REQUIRED)
    t = table.pop("t")
    if t.size == 0:
        raise FileFormatError(f"{path}: no samples")
    if not np.all(np.isfinite(t)):
        raise FileFormatError(f"{path}: column 't' has empty or non-finite values")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise FileFormatError(f"{path}: t is not strictly increasing at row {k + 2}")
    xyz = np.column_stack([table.pop("x"), table.pop("y"), table.pop("z")])
    valid = table.pop("valid", None)
    if valid is not None:
        xyz[~(valid > 0.5)] = np.nan
    return Trajectory(t, xyz, table)


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else repr(float(v))


def _fmt_int(v: float) -> str:
    """An integer-valued number as an integer (``118``, not ``118.0``); others as :func:`_fmt`."""
    f = float(v)
    return str(int(f)) if np.isfinite(f) and f == int(f) else _fmt(f)


def trajectory_csv_text(traj: Trajectory) -> str:
    """The CSV text of a trajectory (full float precision, empty cells for NaN; the
    :data:`INTEGER_COLUMNS` as integers)."""
    names = ["t", "x", "y", "z", *[c for c in traj.columns if c != "valid"], "valid"]
    cols = [traj.t, traj.xyz[:, 0], traj.xyz[:, 1], traj.xyz[:, 2]]
    cols += [traj.columns[c] for c in names[4:-1]]
    cols.append(traj.valid.astype(np.float64))
    fmts = [_fmt_int if n in INTEGER_COLUMNS else _fmt for n in names[:-1]]
    out = io.StringIO()
    out.write(",".join(names) + "\n")
    for i in range(len(traj)):
        vals = [f(c[i]) for f, c in zip(fmts, cols[:-1], strict=True)]
        vals.append("1" if cols[-1][i] > 0 else "0")
        out.write(",".join(vals) + "\n")
    return out.getvalue()


def write_trajectory_csv(traj: Trajectory, path: str | os.PathLike[str]) -> None:
    """Write a trajectory CSV atomically."""
    atomic_write_text(path, trajectory_csv_text(traj))


def write_trajectory_npz(traj: Trajectory, path: str | os.PathLike[str]) -> None:
    """Write ``t``, ``xyz`` and each extra column as ``col_<name>`` (no object arrays)."""
    arrays = {"t": traj.t, "xyz": traj.xyz}
    arrays.update({f"col_{k}": v for k, v in traj.columns.items()})
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


def read_trajectory_npz(path: str | os.PathLike[str]) -> Trajectory:
    """Read a trajectory NPZ written by :func:`write_trajectory_npz` (never unpickles)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if "t" not in z.files or "xyz" not in z.files:
                raise FileFormatError(f"{path}: not a trajectory NPZ (needs arrays t and xyz)")
            t, xyz = z["t"], z["xyz"]
            cols = {k[4:]: z[k] for k in z.files if k.startswith("col_")}
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise FileFormatError(f"{path}: not a readable NPZ file ({e})") from None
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
