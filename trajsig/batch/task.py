"""The batch task: one recording through ``trajsig run`` (runs on a worker)."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import time
from collections.abc import Mapping
from pathlib import Path

from trajsig.batch.bookkeeping import (
    _state_path,
    _write_own,
    is_done,
    report_row,
)
from trajsig.batch.manifest import (
    Recording,
)
from trajsig.distributed import (
    one_line,
    single_threaded,
)
from trajsig.pipeline.json_types import Json, JsonDict

# --------------------------------------------------------------------------------------------
# The task: one recording (runs on a worker)
# --------------------------------------------------------------------------------------------

def process_recording(rec: Recording, opts: Mapping[str, Json], out: str, stamp: Mapping[str, Json],
                      digest: str) -> JsonDict:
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
    row: JsonDict = {"name": rec.name}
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


def _run_one(rec: Recording, opts: Mapping[str, Json], folder: Path) -> None:
    """``trajsig run`` itself (its checks, its pipeline, its atomic output folder)."""
    from trajsig.cli_common import warnings_as_lines
    from trajsig.commands import run as run_cmd

    ns = argparse.Namespace(**opts, left=rec.left, right=rec.right, rig=rec.rig, out=str(folder),
                            rrd=None, force=True, command="run")

    with warnings_as_lines("run"):
        run_cmd.run(ns)


# --------------------------------------------------------------------------------------------
