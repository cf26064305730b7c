"""Batch manifest: the :class:`Recording` rows, name checks and reading the manifest CSV."""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from trajsig.signature.errors import InputError
from trajsig.signature.trajectory_io import read_text_file

SCHEMA = "trajsig.batch/1"
MANIFEST_COLUMNS = ("name", "left", "right", "rig")
ROW_COLUMNS = ("name", "status", "seconds", "frames", "tracked", "error")
#: The main report figures in each row (report.json path → column).
FIGURE_COLUMNS: dict[str, tuple[str, ...]] = {
    "tracked_fraction": ("tracking", "tracked_fraction"),
    "reproj_median_px": ("tracking", "reproj_err_px", "median"),
    "epipolar_median_px": ("tracking", "epipolar_err_px", "median"),
    "arc_length": ("signature", "arc_length"),
    "samples": ("signature", "samples"),
}
STATE_DIR = ".batch"
#: ``trajsig run`` options that batch sets per row itself (or does not offer).
PER_ROW_DESTS = frozenset({"left", "right", "rig", "out", "rrd", "force", "help"})
_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
_RESERVED = {"batch.csv", "batch.json", STATE_DIR}


# --------------------------------------------------------------------------------------------
# The manifest
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Recording:
    """One manifest row: a stereo recording and its rig.

    Attributes:
        name: output folder name (letters, digits, ``.``, ``_``, ``-``; not starting with ``.``).
        left, right: the two streams (video, image folder or glob), as :func:`trajsig run` takes.
        rig: calibrated rig file.
        extra: the manifest's further columns (``label``, ``subject``...), carried into the rows.
    """

    name: str
    left: str
    right: str
    rig: str
    extra: Mapping[str, str] = field(default_factory=dict)


def check_name(name: str, where: str = "") -> None:
    """Refuse names that are not safe single folder names."""
    if not _SAFE_NAME.fullmatch(name) or name in _RESERVED or name.endswith((".partial", ".old")):
        raise InputError(f"{where}name {name!r} is not a safe folder name (letters, digits, '.', '_', '-', "
                         "not starting with '.', at most 128 characters)")


def check_recordings(recordings: Sequence[Recording], where: str = "") -> None:
    """Names safe and unique, paths given, carried columns not clashing with the row's own."""
    if not recordings:
        raise InputError(f"{where}no recordings")
    seen: set[str] = set()
    own = set(ROW_COLUMNS) | set(FIGURE_COLUMNS)
    for rec in recordings:
        check_name(rec.name, where)
        if rec.name in seen:
            raise InputError(f"{where}duplicate name {rec.name!r}")
        seen.add(rec.name)
        for col in ("left", "right", "rig"):
            if not str(getattr(rec, col)).strip():
                raise InputError(f"{where}row {rec.name!r}: empty {col}")
        clash = own & set(rec.extra)
        if clash:
            raise InputError(f"{where}column {sorted(clash)[0]!r} is one of batch.csv's own columns; "
                             "rename it")


def _resolve(value: str, base: Path) -> str:
    p = Path(value)
    return str(p if p.is_absolute() else base / p)


def recording(name: str, left: str | os.PathLike[str], right: str | os.PathLike[str],
              rig: str | os.PathLike[str], **extra: object) -> Recording:
    """A :class:`Recording` with absolute paths (relative ones are taken from the current folder)."""
    return Recording(name, str(Path(left).absolute()), str(Path(right).absolute()), str(Path(rig).absolute()),
                     {k: str(v) for k, v in extra.items()})


def read_manifest(path: str | os.PathLike[str]) -> tuple[Recording, ...]:
    """Read a batch manifest (paths relative to its folder become absolute).

    Raises :class:`InputError` (one line, naming the file) for an empty file, missing columns,
    ragged rows, empty paths, duplicate or unsafe names.
    """
    p = Path(path)
    text = read_text_file(p, "manifest file")
    rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    where = f"{p}: "
    if not rows:
        raise InputError(f"{where}empty manifest (expected a header {','.join(MANIFEST_COLUMNS)})")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in MANIFEST_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{where}manifest header lacks column(s) {','.join(missing)} "
                         f"(expected {','.join(MANIFEST_COLUMNS)}, got {','.join(header)[:80]!r})")
    if len(set(header)) != len(header):
        raise InputError(f"{where}manifest header repeats a column")
    if len(rows) == 1:
        raise InputError(f"{where}manifest lists no recordings")
    base = p.absolute().parent
    recs = []
    for lineno, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise InputError(f"{where}line {lineno}: {len(r)} fields, the header has {len(header)}")
        d = dict(zip(header, (c.strip() for c in r), strict=True))
        for col in ("left", "right", "rig"):
            if not d[col]:
                raise InputError(f"{where}line {lineno}: empty {col}")
        try:
            check_name(d["name"])
        except InputError as e:
            raise InputError(f"{where}line {lineno}: {e}") from None
        recs.append(Recording(d["name"], _resolve(d["left"], base), _resolve(d["right"], base),
                              _resolve(d["rig"], base),
                              {k: v for k, v in d.items() if k not in MANIFEST_COLUMNS}))
    check_recordings(recs, where)
    return tuple(recs)
