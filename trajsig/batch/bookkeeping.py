"""Inputs' stamp (size + modification time), per-row state under ``OUT/.batch`` and report rows."""

from __future__ import annotations

import glob
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from trajsig.batch.manifest import (
    FIGURE_COLUMNS,
    STATE_DIR,
    Recording,
)
from trajsig.pipeline.json_types import Json, JsonDict
from trajsig.signature.atomic import atomic_write_text, output_policy
from trajsig.signature.errors import InputError

# --------------------------------------------------------------------------------------------
# Inputs' stamp (size + modification time) and row bookkeeping
# --------------------------------------------------------------------------------------------

def _files_of(src: str, what: str) -> list[Path]:
    p = Path(src)
    if p.is_file():
        return [p]
    if p.is_dir():
        return sorted(q for q in p.iterdir() if q.is_file())
    if any(c in src for c in "*?["):
        hits = sorted(Path(q) for q in glob.glob(src) if Path(q).is_file())
        if hits:
            return hits
        raise InputError(f"--{what} {src}: no file matches")
    raise InputError(f"--{what} {src}: no such file or directory")


def input_stamp(rec: Recording, opts: Mapping[str, Json]) -> dict[str, list[list[Json]]]:
    """Size and modification time (ns) of every input file of ``rec`` (the streams' files, the
    rig, a speed profile); raises :class:`InputError` for a missing input."""
    srcs = {"left": rec.left, "right": rec.right, "rig": rec.rig}
    if opts.get("speed_profile"):
        srcs["speed-profile"] = str(opts["speed_profile"])
    out: dict[str, list[list[Json]]] = {}
    for what, src in srcs.items():
        files = _files_of(src, what)
        out[what] = [[str(f.resolve()), (st := f.stat()).st_size, st.st_mtime_ns] for f in files]
    return out


def _write_own(path: Path, text: str) -> None:
    """Write one of batch's own files (batch.csv, batch.json, .batch/*) atomically, replacing
    the earlier version: they are batch's bookkeeping, not user files."""
    with output_policy(True):
        atomic_write_text(path, text)


def _state_path(out: Path, name: str, ext: str = ".json") -> Path:
    return out / STATE_DIR / f"{name}{ext}"


def read_state(out: Path, name: str) -> JsonDict | None:
    """The bookkeeping of row ``name`` (None when absent or unreadable)."""
    try:
        d = json.loads(_state_path(out, name).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def outputs_complete(folder: Path) -> bool:
    """report.json is there and every output it lists exists."""
    try:
        rep = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    names = rep.get("outputs") or {}
    return bool(names) and all((folder / n).exists() for n in names.values() if not os.path.isabs(n))


def is_done(out: Path, rec: Recording, stamp: Mapping[str, Json], digest: str) -> bool:
    """Row ``rec`` finished earlier with these very inputs and settings, and its folder is complete."""
    st = read_state(out, rec.name)
    return (st is not None and st.get("state") == "done" and st.get("digest") == digest
            and st.get("inputs") == json.loads(json.dumps(stamp)) and outputs_complete(out / rec.name))


def _dig(d: Json, path: Sequence[str]) -> Json:
    for k in path:
        if not isinstance(d, Mapping):
            return None
        d = d.get(k)
    return d


def report_row(folder: Path) -> JsonDict:
    """frames, tracked and the :data:`FIGURE_COLUMNS` from ``folder/report.json``."""
    rep = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    row: JsonDict = {"frames": _dig(rep, ("tracking", "frames_total")),
                           "tracked": _dig(rep, ("tracking", "frames_tracked"))}
    for col, path in FIGURE_COLUMNS.items():
        row[col] = _dig(rep, path)
    primary = _dig(rep, ("settings", "primary_variant"))
    figs = _dig(rep, ("reproduction", primary)) if primary else None
    row["ubar"] = figs.get("ubar") if isinstance(figs, Mapping) else None
    return row
