"""Reading a recording back (tests, ``trajsig view --summary``)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from rerun.chunk import Chunk

# --------------------------------------------------------------------------------------------
# Reading a recording back (tests, `trajsig view --summary`)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class EntitySummary:
    """What a recording holds for one entity (path without the leading '/')."""

    path: str
    components: frozenset[str]          # e.g. {"EncodedImage:blob", "Boxes2D:half_sizes"}
    component_types: frozenset[str]     # e.g. {"rerun.components.Blob"}
    archetypes: frozenset[str]          # e.g. {"EncodedImage", "Boxes2D"}
    rows: int                           # temporal rows (all chunks)
    static_rows: int
    timelines: frozenset[str]


@dataclass
class _Tally:
    """What :func:`summarize_rrd` collects per entity while it streams the chunks."""

    components: set[str] = field(default_factory=set)
    component_types: set[str] = field(default_factory=set)
    archetypes: set[str] = field(default_factory=set)
    rows: int = 0
    static_rows: int = 0
    timelines: set[str] = field(default_factory=set)


def _data_fields(chunk: Chunk) -> list[tuple[str, dict[str, str]]]:
    schema = chunk.to_record_batch().schema
    out = []
    for f in schema:
        md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        if md.get("rerun:kind") == "data":
            out.append((f.name, md))
    return out


def summarize_rrd(path: str | os.PathLike[str]) -> dict[str, EntitySummary]:
    """Entities of the first recording in ``path`` with their components and row counts."""
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such recording")
    acc: dict[str, _Tally] = {}
    for chunk in RrdReader(p).stream():
        e = acc.setdefault(chunk.entity_path.lstrip("/"), _Tally())
        for name, md in _data_fields(chunk):
            e.components.add(md.get("rerun:component", name))
            if "rerun:component_type" in md:
                e.component_types.add(md["rerun:component_type"])
            if "rerun:archetype" in md:
                e.archetypes.add(md["rerun:archetype"].rsplit(".", 1)[-1])
        e.timelines.update(chunk.timeline_names)
        if chunk.is_static:
            e.static_rows += chunk.num_rows
        else:
            e.rows += chunk.num_rows
    return {k: EntitySummary(k, frozenset(v.components), frozenset(v.component_types),
                             frozenset(v.archetypes), v.rows, v.static_rows, frozenset(v.timelines))
            for k, v in sorted(acc.items())}


def read_component(path: str | os.PathLike[str], entity: str, component: str,
                   timeline: str = "frame") -> tuple[np.ndarray, list[object]]:
    """Rows of one component of ``entity``: (times on ``timeline`` (R,) int64, values as Python lists).

    Static rows get time -1. Rows are sorted by time.
    """
    from rerun.chunk import RrdReader

    want = "/" + entity.lstrip("/")
    times: list[int] = []
    values: list[object] = []
    for chunk in RrdReader(Path(path)).stream():
        if chunk.entity_path != want:
            continue
        rb = chunk.to_record_batch()
        if component not in rb.schema.names:
            continue
        col = rb.column(component).to_pylist()
        if chunk.is_static:
            tt = [-1] * len(col)
        else:
            has = timeline in rb.schema.names
            tt = rb.column(timeline).cast("int64").to_pylist() if has else [-1] * len(col)
        for ti, v in zip(tt, col, strict=True):
            if v is not None:
                times.append(int(ti))
                values.append(v)
    order = np.argsort(np.asarray(times, dtype=np.int64), kind="stable")
    return np.asarray(times, dtype=np.int64)[order], [values[i] for i in order]


def blueprint_count(path: str | os.PathLike[str]) -> int:
    """Number of blueprint stores saved in the recording file."""
    from rerun.chunk import RrdReader

    return len(RrdReader(Path(path)).blueprints())


def last_frame(path: str | os.PathLike[str], entity: str | None = None,
               timeline: str = "frame") -> int | None:
    """The last time on ``timeline`` of ``entity`` (default: of any entity) in the recording, or
    None when nothing is on that timeline."""
    from rerun.chunk import RrdReader

    want = None if entity is None else "/" + entity.lstrip("/")
    last: int | None = None
    for chunk in RrdReader(Path(path)).stream():
        if chunk.is_static or (want is not None and chunk.entity_path != want):
            continue
        if timeline not in chunk.timeline_names:
            continue
        col = chunk.to_record_batch().column(timeline).cast("int64").to_pylist()
        vals = [v for v in col if v is not None]
        if vals:
            last = max(vals) if last is None else max(last, max(vals))
    return last
