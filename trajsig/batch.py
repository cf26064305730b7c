"""``trajsig batch``: many stereo recordings through ``trajsig run``, one Dask task each.

A manifest CSV (``name,left,right,rig`` + carried columns) lists the recordings; each one's
outputs go to ``OUT/<name>/`` exactly as ``trajsig run --out OUT/<name>`` writes them (staged
in a hidden sibling and renamed, so a folder is complete or absent). Rows stream into
``OUT/batch.csv`` as tasks finish; ``OUT/batch.json`` adds totals, settings and versions at the
end. Bookkeeping for re-runs lives in ``OUT/.batch/<name>.json`` (inputs' size + mtime and the
settings digest of the finished row) and ``OUT/.batch/<name>.log`` (the run's messages).

Python use (a notebook)::

    from trajsig.batch import Recording, run_batch
    from trajsig.distributed import ClusterOptions

    recs = [Recording("take1", "l1.avi", "r1.avi", "rig.yaml", {"subject": "A"})]
    summary = run_batch(recs, "out", options={"rerun": False}, cluster=ClusterOptions(workers=2))
    summary.rows   # one dict per recording, the columns of batch.csv
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import glob
import hashlib
import io
import json
import os
import platform
import re
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from trajsig import __version__
from trajsig.distributed import (
    ClusterOptions,
    Progress,
    TaskFailure,
    dashboard_link,
    dask_client,
    one_line,
    single_threaded,
    stream_tasks,
)
from trajsig.signature.atomic import atomic_write_text, output_policy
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
              rig: str | os.PathLike[str], **extra: Any) -> Recording:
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


# --------------------------------------------------------------------------------------------
# `trajsig run` options
# --------------------------------------------------------------------------------------------

class _OneParser:
    """Stands in for argparse's sub-parsers so ``trajsig.commands.run.register`` builds its
    parser here (``trajsig batch`` takes every ``run`` option without copying their list)."""

    def __init__(self) -> None:
        self.parser: argparse.ArgumentParser | None = None

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        self.parser = argparse.ArgumentParser(prog=f"trajsig {name}", add_help=False)
        return self.parser


def run_parser() -> argparse.ArgumentParser:
    """``trajsig run``'s own argument parser."""
    from trajsig.commands import run as run_cmd

    sub = _OneParser()
    run_cmd.register(sub)  # type: ignore[arg-type]
    assert sub.parser is not None
    return sub.parser


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """Add every ``trajsig run`` option except the per-recording ones (``--left``, ``--right``,
    ``--rig``, ``--out``, ``--rrd``, ``--force``), in run's groups."""
    src = run_parser()
    groups = {id(a): g for g in src._action_groups for a in g._group_actions}
    made: dict[int, Any] = {}
    for action in src._actions:
        if action.dest in PER_ROW_DESTS:
            continue
        g = groups.get(id(action))
        if g is None or g.title in ("options", "optional arguments", "positional arguments"):
            parser._add_action(action)
            continue
        if id(g) not in made:
            made[id(g)] = parser.add_argument_group(g.title, g.description)
        made[id(g)]._add_action(action)


def run_option_defaults() -> dict[str, Any]:
    """``trajsig run``'s option defaults by destination name (``rerun``, ``estimator``...)."""
    return {a.dest: a.default for a in run_parser()._actions
            if a.dest not in PER_ROW_DESTS and a.dest != argparse.SUPPRESS}


def run_options(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The run options: defaults with ``overrides``; unknown names raise :class:`InputError`.
    Paths among them (``speed_profile``) become absolute (the workers may have another cwd)."""
    opts = run_option_defaults()
    unknown = sorted(set(overrides or {}) - set(opts))
    if unknown:
        raise InputError(f"unknown trajsig run option(s) {', '.join(unknown)} "
                         f"(known: {', '.join(sorted(opts))})")
    opts.update(overrides or {})
    if opts.get("speed_profile"):
        opts["speed_profile"] = str(Path(opts["speed_profile"]).resolve())
    return opts


def check_run_options(opts: Mapping[str, Any]) -> None:
    """The checks ``trajsig run`` makes on its options, once, before any task is sent: its range
    checks and its option builders (tracking, smoothing, describing, the reproduction variant)."""
    from trajsig.commands import reproduce as reproduce_cmd
    from trajsig.commands import run as run_cmd

    ns = argparse.Namespace(**opts)
    if (getattr(ns, "roi_left", None) is None) != (getattr(ns, "roi_right", None) is None):
        raise InputError("give both --roi-left and --roi-right, or neither")
    if not 1 <= int(getattr(ns, "jpeg_quality", 80)) <= 100:
        raise InputError(f"--jpeg-quality must be in 1..100, got {ns.jpeg_quality}")
    if not 0 < float(getattr(ns, "image_scale", 0.5)) <= 1:
        raise InputError(f"--image-scale must be in (0, 1], got {ns.image_scale:g}")
    if getattr(ns, "max_frames", None) is not None and ns.max_frames < 1:
        raise InputError(f"--max-frames must be positive, got {ns.max_frames}")
    builders = [getattr(run_cmd, n, None) for n in ("tracking_config", "smoothing_steps", "describe_options")]
    builders.append(getattr(reproduce_cmd, "variant_from_args", None))
    for build in builders:
        if build is None:
            continue
        try:
            build(ns)
        except InputError:
            raise
        except ValueError as e:
            raise InputError(one_line(e)) from None


def settings_digest(opts: Mapping[str, Any]) -> str:
    """SHA-256 of the run options and the trajsig version (a change redoes every row)."""
    blob = json.dumps({"trajsig": __version__, "options": {k: repr(v) for k, v in sorted(opts.items())}},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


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


def input_stamp(rec: Recording, opts: Mapping[str, Any]) -> dict[str, list[list[Any]]]:
    """Size and modification time (ns) of every input file of ``rec`` (the streams' files, the
    rig, a speed profile); raises :class:`InputError` for a missing input."""
    srcs = {"left": rec.left, "right": rec.right, "rig": rec.rig}
    if opts.get("speed_profile"):
        srcs["speed-profile"] = str(opts["speed_profile"])
    out: dict[str, list[list[Any]]] = {}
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


def read_state(out: Path, name: str) -> dict[str, Any] | None:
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


def is_done(out: Path, rec: Recording, stamp: Mapping[str, Any], digest: str) -> bool:
    """Row ``rec`` finished earlier with these very inputs and settings, and its folder is complete."""
    st = read_state(out, rec.name)
    return (st is not None and st.get("state") == "done" and st.get("digest") == digest
            and st.get("inputs") == json.loads(json.dumps(stamp)) and outputs_complete(out / rec.name))


def _dig(d: Any, path: Sequence[str]) -> Any:
    for k in path:
        if not isinstance(d, Mapping):
            return None
        d = d.get(k)
    return d


def report_row(folder: Path) -> dict[str, Any]:
    """frames, tracked and the :data:`FIGURE_COLUMNS` from ``folder/report.json``."""
    rep = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    row: dict[str, Any] = {"frames": _dig(rep, ("tracking", "frames_total")),
                           "tracked": _dig(rep, ("tracking", "frames_tracked"))}
    for col, path in FIGURE_COLUMNS.items():
        row[col] = _dig(rep, path)
    primary = _dig(rep, ("settings", "primary_variant"))
    figs = _dig(rep, ("reproduction", primary)) if primary else None
    row["ubar"] = figs.get("ubar") if isinstance(figs, Mapping) else None
    return row


# --------------------------------------------------------------------------------------------
# The task: one recording (runs on a worker)
# --------------------------------------------------------------------------------------------

def process_recording(rec: Recording, opts: Mapping[str, Any], out: str, stamp: Mapping[str, Any],
                      digest: str) -> dict[str, Any]:
    """Run ``trajsig run`` on ``rec`` into ``out/<name>``; the row (never raises for a bad
    recording: its message goes into ``error``).

    Idempotent, as Dask's retry of a lost worker needs: a row whose bookkeeping already says
    done with these inputs is reported, not redone; otherwise ``run`` stages the folder and
    renames it over any earlier one, so there is never a second copy.
    """
    import psutil

    t0 = time.perf_counter()
    out_p = Path(out)
    folder = out_p / rec.name
    row: dict[str, Any] = {"name": rec.name}
    if is_done(out_p, rec, stamp, digest):  # a retried task whose first run had finished
        row.update(status="ok", error="", **report_row(folder))
    else:
        log = io.StringIO()
        try:
            with single_threaded(), contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                _run_one(rec, opts, folder)
            row.update(status="ok", error="", **report_row(folder))
            state = {"state": "done", "digest": digest, "inputs": stamp,
                     "seconds": time.perf_counter() - t0}
            _write_own(_state_path(out_p, rec.name), json.dumps(state, indent=1) + "\n")
        except Exception as e:  # any failure of this recording is its row's error
            row.update(status="error", error=one_line(e))
            print(f"trajsig batch: error: {row['error']}", file=log)
        with contextlib.suppress(OSError):
            _write_own(_state_path(out_p, rec.name, ".log"), log.getvalue())
    row["seconds"] = time.perf_counter() - t0
    row["worker_rss_mb"] = psutil.Process().memory_info().rss / 2**20
    row["worker_pid"] = os.getpid()
    return row


def _run_one(rec: Recording, opts: Mapping[str, Any], folder: Path) -> None:
    """``trajsig run`` itself (its checks, its pipeline, its atomic output folder)."""
    from trajsig.commands import run as run_cmd

    ns = argparse.Namespace(**opts, left=rec.left, right=rec.right, rig=rec.rig, out=str(folder),
                            rrd=None, force=True, command="run")

    def warn(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        print(f"trajsig run: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = warn
        run_cmd.run(ns)


# --------------------------------------------------------------------------------------------
# The driver
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class BatchSummary:
    """What a batch did: the rows (manifest order, the columns of batch.csv), totals, files."""

    rows: tuple[dict[str, Any], ...]
    totals: Mapping[str, Any]
    csv_path: Path
    json_path: Path

    @property
    def ok(self) -> bool:
        """Every row ``ok`` or ``skipped``."""
        return all(r["status"] != "error" for r in self.rows)


def columns(recordings: Sequence[Recording]) -> list[str]:
    """batch.csv's columns: the row's own, the carried ones (first-seen order), the figures."""
    carried: list[str] = []
    for r in recordings:
        carried += [k for k in r.extra if k not in carried]
    return [*ROW_COLUMNS, *carried, *FIGURE_COLUMNS, "ubar"]


def _cell(v: Any) -> str:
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

    def write(self, row: Mapping[str, Any]) -> None:
        self._w.writerow([_cell(row.get(c)) for c in self.cols])
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def csv_text(rows: Iterable[Mapping[str, Any]], cols: Sequence[str]) -> str:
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
              options: Mapping[str, Any] | None = None, cluster: ClusterOptions | None = None,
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


def plan_row(out: Path, rec: Recording, stamp: Mapping[str, Any], digest: str, force: bool) -> str:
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


def _process(recs: Sequence[Recording], out_p: Path, opts: Mapping[str, Any], digest: str, force: bool,
             cl: ClusterOptions, client: Any, stack: contextlib.ExitStack, progress: Progress | None,
             say: Callable[[str], None]) -> dict[str, dict[str, Any]]:
    """Decide each row (error / skipped / to do), run the ones to do, stream the rows out."""
    (out_p / STATE_DIR).mkdir(parents=True, exist_ok=True)
    clean_stale(out_p, (r.name for r in recs))
    cols = columns(recs)
    rows: dict[str, dict[str, Any]] = {}
    todo: list[tuple[Recording, dict[str, Any]]] = []
    prog = progress or Progress(len(recs), "trajsig batch: ", bar=False, stream=io.StringIO())
    writer = _RowWriter(out_p / "batch.csv", cols)

    def finish(row: dict[str, Any], rec: Recording) -> None:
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


def _task(item: tuple[Recording, Mapping[str, Any]], opts: Mapping[str, Any], out: str,
          digest: str) -> dict[str, Any]:
    return process_recording(item[0], opts, out, item[1], digest)


def _json_value(v: Any) -> Any:
    if isinstance(v, str | int | bool) or v is None:
        return v
    if isinstance(v, float):
        return v if v == v and abs(v) != float("inf") else None
    if isinstance(v, list | tuple):
        return [_json_value(x) for x in v]
    return repr(v)
