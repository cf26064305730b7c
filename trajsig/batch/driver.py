"""The batch driver: plans rows, streams tasks through Dask, writes ``batch.csv``/``batch.json``."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import platform
import shutil
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from trajsig import __version__
from trajsig.batch.bookkeeping import (
    _state_path,
    _write_own,
    input_stamp,
    is_done,
    read_state,
    report_row,
)
from trajsig.batch.manifest import (
    FIGURE_COLUMNS,
    ROW_COLUMNS,
    SCHEMA,
    STATE_DIR,
    Recording,
    check_recordings,
    read_manifest,
)
from trajsig.batch.options import (
    check_run_options,
    run_options,
    settings_digest,
)
from trajsig.batch.task import process_recording
from trajsig.distributed import (
    ClusterOptions,
    Progress,
    TaskFailure,
    dashboard_link,
    dask_client,
    one_line,
    stream_tasks,
)
from trajsig.pipeline.json_types import Json, JsonDict
from trajsig.signature.errors import InputError

# The driver
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BatchSummary:
    """What a batch did: the rows (manifest order, the columns of batch.csv), totals, files."""

    rows: tuple[JsonDict, ...]
    totals: JsonDict
    csv_path: Path
    json_path: Path

    @property
    def ok(self) -> bool:
        """Every row ``ok`` or ``skipped``."""
        return all(r["status"] != "error" for r in self.rows)

if TYPE_CHECKING:
    from distributed import Client


def columns(recordings: Sequence[Recording]) -> list[str]:
    """batch.csv's columns: the row's own, the carried ones (first-seen order), the figures."""
    carried: list[str] = []
    for r in recordings:
        carried += [k for k in r.extra if k not in carried]
    return [*ROW_COLUMNS, *carried, *FIGURE_COLUMNS, "ubar"]


def _cell(v: Json) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}" if v == v else ""
    return str(v)


class _RowWriter:
    """batch.csv, one line appended (and flushed to disk) per finished row."""

    def __init__(self, path: Path, cols: Sequence[str]) -> None:
        self.cols = list(cols)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(",".join(self.cols) + "\n", encoding="utf-8")
        os.replace(tmp, path)
        self._f: TextIO = path.open("a", encoding="utf-8", newline="")
        self._w = csv.writer(self._f, lineterminator="\n")

    def write(self, row: Mapping[str, Json]) -> None:
        self._w.writerow([_cell(row.get(c)) for c in self.cols])
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def csv_text(rows: Iterable[Mapping[str, Json]], cols: Sequence[str]) -> str:
    """batch.csv's text for ``rows``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue()


def check_out_dir(out: Path, force: bool) -> None:
    """``out`` must be new, empty, or an earlier batch's folder (resumed); anything else needs
    ``--force`` (which never deletes files batch did not write)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"output {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not (out / STATE_DIR).is_dir() and not force:
        raise InputError(f"output directory {out} is not empty and holds no earlier batch; "
                         "pass --force to write into it")


def clean_stale(out: Path, names: Iterable[str]) -> None:
    """Remove staging folders left by killed runs (``.<name>.*.partial`` / ``.old``)."""
    for name in names:
        for pat in (f".{name}.*.partial", f".{name}.*.old"):
            for p in out.glob(pat):
                shutil.rmtree(p, ignore_errors=True)


def versions() -> dict[str, str]:
    """Versions of trajsig, Python and the libraries that shape the results."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"trajsig": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "opencv-python-headless", "PyWavelets", "numba", "dask", "distributed",
                "rerun-sdk"):
        with contextlib.suppress(PackageNotFoundError):
            out[pkg] = version(pkg)
    return out


def run_batch(recordings: Sequence[Recording] | str | os.PathLike[str], out: str | os.PathLike[str], *,
              options: Mapping[str, Json] | None = None, cluster: ClusterOptions | None = None,
              force: bool = False, progress: Progress | None = None,
              say: Callable[[str], None] | None = None) -> BatchSummary:
    """Process ``recordings`` (or the manifest at that path) into ``out``; the summary.

    ``options``: ``trajsig run`` options by destination name (``{"rerun": False,
    "estimator": "joint", "scale": 0.5}``), the rest at run's defaults. ``cluster``: where
    (default: a local cluster, one worker per core). Rows whose outputs are complete with the
    same inputs and settings are ``skipped`` unless ``force``. Bad rows become ``error`` rows;
    invalid recordings/options raise :class:`InputError` before anything runs.
    """
    recs = read_manifest(recordings) if isinstance(recordings, str | os.PathLike) else tuple(recordings)
    check_recordings(recs)
    opts = run_options(options)
    check_run_options(opts)
    cl = cluster or ClusterOptions()
    out_p = Path(out).resolve()
    check_out_dir(out_p, force)
    say = say or (lambda _m: None)
    digest = settings_digest(opts)
    t_start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        # a remote cluster is connected first (cheap; a wrong address fails before anything is
        # written); a local one is started only when some recording needs processing
        client = stack.enter_context(dask_client(cl)) if cl.scheduler else None
        rows = _process(recs, out_p, opts, digest, force, cl, client, stack, progress, say)
    ordered = tuple(rows[r.name] for r in recs if r.name in rows)
    cols = columns(recs)
    statuses = [r["status"] for r in ordered]
    totals = {"recordings": len(recs), "ok": statuses.count("ok"), "error": statuses.count("error"),
              "skipped": statuses.count("skipped"), "wall_seconds": time.perf_counter() - t_start,
              "task_seconds": sum(r.get("seconds") or 0.0 for r in ordered if r["status"] == "ok")}
    _write_own(out_p / "batch.csv", csv_text(ordered, cols))
    doc = {"schema": SCHEMA, "versions": versions(), "totals": totals,
           "cluster": {"scheduler": cl.scheduler, "workers": None if cl.scheduler else cl.n_local_workers},
           "settings": {"run_options": {k: _json_value(v) for k, v in sorted(opts.items())},
                        "digest": digest},
           "columns": cols, "rows": [{k: _json_value(v) for k, v in r.items()} for r in ordered]}
    _write_own(out_p / "batch.json", json.dumps(doc, indent=1, allow_nan=False,
                                                       default=str) + "\n")
    return BatchSummary(ordered, totals, out_p / "batch.csv", out_p / "batch.json")


def plan_row(out: Path, rec: Recording, stamp: Mapping[str, Json], digest: str, force: bool) -> str:
    """``skip`` (finished with these inputs and settings), ``run``, or the error message for a
    folder ``OUT/<name>`` that batch did not write (replaced only with ``force``)."""
    if not force and is_done(out, rec, stamp, digest):
        return "skip"
    if (out / rec.name).exists() and read_state(out, rec.name) is None and not force:
        return f"{out / rec.name} exists and was not written by trajsig batch; pass --force to replace it"
    return "run"


#: Modules ``trajsig run`` imports lazily; :func:`warm_up` loads them on every worker at once.
WARM_MODULES = ("trajsig.commands.run", "trajsig.commands.reproduce", "trajsig.pipeline",
                "trajsig.calibration.rig_io", "trajsig.capture.stereo_tracking",
                "trajsig.signature.smoothing", "trajsig.signature.estimation.describe",
                "trajsig.reproduce.reproduce", "trajsig.reproduce.variant", "trajsig.reproduce.pose",
                "trajsig.rerun_log")


def warm_up() -> None:
    """Import the pipeline (run on each worker before the first task); a module that moved is
    skipped (the task imports what it needs anyway)."""
    import importlib

    for name in WARM_MODULES:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)


def _process(recs: Sequence[Recording], out_p: Path, opts: Mapping[str, Json], digest: str, force: bool,
             cl: ClusterOptions, client: Client | None, stack: contextlib.ExitStack,
             progress: Progress | None,
             say: Callable[[str], None]) -> dict[str, JsonDict]:
    """Decide each row (error / skipped / to do), run the ones to do, stream the rows out."""
    (out_p / STATE_DIR).mkdir(parents=True, exist_ok=True)
    clean_stale(out_p, (r.name for r in recs))
    cols = columns(recs)
    rows: dict[str, JsonDict] = {}
    todo: list[tuple[Recording, JsonDict]] = []
    prog = progress or Progress(len(recs), "trajsig batch: ", bar=False, stream=io.StringIO())
    writer = _RowWriter(out_p / "batch.csv", cols)

    def finish(row: JsonDict, rec: Recording) -> None:
        row = {**rec.extra, **row}
        rows[rec.name] = row
        writer.write(row)
        msg = f"{rec.name} {row['status']}" + (f" ({row['seconds']:.1f} s)" if row["status"] == "ok" else "")
        prog.advance(msg + (f": {row['error']}" if row["status"] == "error" else ""))

    try:
        for rec in recs:
            try:
                stamp = input_stamp(rec, opts)
            except InputError as e:
                finish({"name": rec.name, "status": "error", "seconds": 0.0, "error": one_line(e)}, rec)
                continue
            decision = plan_row(out_p, rec, stamp, digest, force)
            if decision == "skip":
                finish({"name": rec.name, "status": "skipped", "seconds": 0.0, "error": "",
                        **report_row(out_p / rec.name)}, rec)
                continue
            if decision != "run":
                finish({"name": rec.name, "status": "error", "seconds": 0.0, "error": decision}, rec)
                continue
            # claim the row: its folder is batch's to replace from now on
            _write_own(_state_path(out_p, rec.name), json.dumps({"state": "pending"}) + "\n")
            todo.append((rec, stamp))
        if todo:
            if client is None:
                client = stack.enter_context(dask_client(cl))
            client.run(warm_up)  # imports in every worker at once, not in each one's first task
            link = dashboard_link(client)
            n_workers = len(client.scheduler_info().get("workers", {}))
            say(f"{len(todo)} recording(s) to process on {n_workers} Dask worker(s)"
                + (f"; dashboard {link}" if link else ""))
            for i, res in stream_tasks(client, _task, todo, opts, str(out_p), digest,
                                       key_prefix="trajsig-batch"):
                rec = todo[i][0]
                if isinstance(res, TaskFailure):
                    res = {"name": rec.name, "status": "error", "seconds": None, "error": res.message}
                finish(res, rec)
    finally:
        writer.close()
        if progress is None:
            prog.close()
    return rows


def _task(item: tuple[Recording, Mapping[str, Json]], opts: Mapping[str, Json], out: str,
          digest: str) -> JsonDict:
    return process_recording(item[0], opts, out, item[1], digest)


def _json_value(v: object) -> Json:
    if isinstance(v, str | int | bool) or v is None:
        return v
    if isinstance(v, float):
        return v if v == v and abs(v) != float("inf") else None
    if isinstance(v, list | tuple):
        return [_json_value(x) for x in v]
    return repr(v)
