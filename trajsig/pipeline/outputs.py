"""The run's output directory: safety checks, staging and the files written into it.

The directory appears only when everything is written (staged in a hidden sibling, then renamed):
``traj.csv`` tracked trajectory · ``smooth.csv`` smoothed · ``sig.npz`` signature · ``rep.csv``
primary reproduction · ``rep_<variant>.csv`` further variants · ``report.json`` figures ·
``run.rrd`` Rerun recording (or ``--rrd``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import sys
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from trajsig._fileio import commit_staging_dir, make_staging_dir, remove_stale_partials
from trajsig.pipeline.config import PipelineConfig, Processed
from trajsig.pipeline.json_types import Json
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.errors import InputError
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

PathLike = str | os.PathLike[str]


def check_output_dir(out: PathLike, inputs: Sequence[PathLike | None] = (), force: bool = False) -> Path:
    """Validate ``out`` as a run's output directory; returns it as a Path.

    Refuses a file, a non-empty directory without ``force``, and a directory that contains (or
    is) one of the ``inputs`` — replacing it would delete the input.
    """
    out_p = Path(out)
    if out_p.exists() and not out_p.is_dir():
        raise InputError(f"output {out_p} exists and is not a directory")
    res = out_p.resolve()
    for p in inputs:
        if p is None:
            continue
        q = Path(p).resolve()
        if q == res or res in q.parents:
            raise InputError(f"input {p} lies inside the output directory {out_p}; choose another --out")
    if out_p.is_dir() and any(out_p.iterdir()) and not force:
        raise InputError(f"output directory {out_p} is not empty; pass --force to replace it")
    return out_p


@contextlib.contextmanager
def staged_output_dir(out: PathLike, force: bool = False,
                      inputs: Sequence[PathLike | None] = ()) -> Iterator[Path]:
    """Yield a hidden temporary sibling of ``out``; on success it replaces ``out`` in one rename.

    On error the temporary directory is removed and ``out`` is left as it was.
    """
    out_p = check_output_dir(out, inputs, force)
    for stale in remove_stale_partials(out_p):  # left by a run killed with SIGKILL
        print(f"trajsig: removed {stale}, the unfinished output of an earlier killed run", file=sys.stderr)
    tmp = make_staging_dir(out_p)  # .NAME.PID.XXXX.partial, mode 0777 & ~umask
    try:
        yield tmp
        check_output_dir(out_p, inputs, force)  # still safe after the (long) run?
        commit_staging_dir(tmp, out_p, replace=force)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def json_safe(x: object) -> Json:
    """JSON-safe: NaN/inf → None, numpy scalars and arrays → Python, tuples → lists, mappings →
    dicts with string keys; anything else is returned as it is."""
    if isinstance(x, Mapping):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x  # type: ignore[return-value]


def write_report(report: Mapping[str, object], path: PathLike) -> None:
    """report.json (NaN → null), atomically."""
    atomic_write_text(path, json.dumps(json_safe(report), indent=2, sort_keys=False) + "\n")


def write_outputs(out: Path, traj: Trajectory, processed: Processed, config: PipelineConfig
                  ) -> dict[str, Path]:
    """traj.csv, smooth.csv, sig.npz, rep.csv, rep_<variant>.csv into ``out``; key → path."""
    files = {"trajectory": out / "traj.csv", "smoothed": out / "smooth.csv", "signature": out / "sig.npz"}
    save_trajectory(traj, files["trajectory"])
    save_trajectory(processed.smoothed, files["smoothed"])
    save_signature(processed.signature, files["signature"])
    for name, v in processed.variants.items():
        key = "reproduction" if name == config.primary else f"reproduction_{name}"
        files[key] = out / ("rep.csv" if name == config.primary else f"rep_{name}.csv")
        save_trajectory(v.trajectory, files[key])
    return files
