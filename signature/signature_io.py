"""Signature files: CSV (``t,kappa,kappa_s,tau,tau_s[,speed]``, the optional standard-error
columns ``kappa_se,kappa_s_se,tau_se,tau_s_se,speed_se``, then 0/1 flag columns) and NPZ.

The NPZ holds the same columns as arrays plus metadata (estimator and parameters as JSON, units,
start point, initial Frenet frame, lost end samples, flags, extras) and is read with
``allow_pickle=False``.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from trajsig.signature.atomic import atomic_path, atomic_write_text
from trajsig.signature.errors import FileFormatError
from trajsig.signature.signature_type import CHANNELS, SE_CHANNELS, Signature
from trajsig.signature.trajectory_io import read_csv_table

FORMAT_VERSION = 1
_FLAG_PREFIX = "flag_"


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else repr(float(v))


def signature_csv_text(sig: Signature) -> str:
    """CSV text: ``t,kappa,kappa_s,tau,tau_s`` [``,speed``] then ``flag_<name>`` columns."""
    names = ["t", *CHANNELS]
    cols = [sig.t, *(getattr(sig, c) for c in CHANNELS)]
    if sig.speed is not None:
        names.append("speed")
        cols.append(sig.speed)
    for name in SE_CHANNELS:
        if getattr(sig, name) is not None:
            names.append(name)
            cols.append(getattr(sig, name))
    for k, v in sig.flags.items():
        names.append(_FLAG_PREFIX + k)
        cols.append(v.astype(np.float64))
    out = io.StringIO()
    out.write(",".join(names) + "\n")
    for i in range(len(sig)):
        out.write(",".join(_fmt(c[i]) for c in cols) + "\n")
    return out.getvalue()


def write_signature_csv(sig: Signature, path: str | os.PathLike[str]) -> None:
    """Write a signature CSV atomically (the pose and metadata need the NPZ)."""
    atomic_write_text(path, signature_csv_text(sig))


def read_signature_csv(path: str | os.PathLike[str]) -> Signature:
    """Read a signature CSV (no pose: reproduction then starts at the origin, identity frame)."""
    table = read_csv_table(path, ("t", *CHANNELS))
    if table["t"].size == 0:
        raise FileFormatError(f"{path}: no samples")
    flags = {k[len(_FLAG_PREFIX):]: table[k] > 0.5 for k in table if k.startswith(_FLAG_PREFIX)}
    try:
        return Signature(
            t=table["t"], **{c: table[c] for c in CHANNELS}, speed=table.get("speed"),
            estimator="csv", flags=flags, **{n: table.get(n) for n in SE_CHANNELS},
        )
    except ValueError as e:
        raise FileFormatError(f"{path}: {e}") from None


def write_signature_npz(sig: Signature, path: str | os.PathLike[str]) -> None:
    """Write a signature NPZ atomically (plain arrays and strings only, no pickles)."""
    arrays: dict[str, Any] = {"t": sig.t, **{c: getattr(sig, c) for c in CHANNELS}}
    if sig.speed is not None:
        arrays["speed"] = sig.speed
    arrays.update({n: getattr(sig, n) for n in SE_CHANNELS if getattr(sig, n) is not None})
    if sig.start is not None:
        arrays["start"] = sig.start
    if sig.frame is not None:
        arrays["frame"] = sig.frame
    arrays["estimator"] = np.array(sig.estimator)
    arrays["params_json"] = np.array(json.dumps(dict(sig.params), sort_keys=True))
    arrays["units"] = np.array(sig.units)
    arrays["lost_start"] = np.array(sig.lost_start, dtype=np.int64)
    arrays["lost_end"] = np.array(sig.lost_end, dtype=np.int64)
    arrays["format_version"] = np.array(FORMAT_VERSION, dtype=np.int64)
    arrays.update({_FLAG_PREFIX + k: v for k, v in sig.flags.items()})
    arrays.update({f"extra_{k}": v for k, v in sig.extras.items()})
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


def read_signature_npz(path: str | os.PathLike[str]) -> Signature:
    """Read a signature NPZ written by :func:`write_signature_npz` (never unpickles)."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            files = set(z.files)
            need = {"t", *CHANNELS}
            if not need <= files:
                raise FileFormatError(
                    f"{p}: not a signature NPZ (missing {','.join(sorted(need - files))})"
                )
            version = int(z["format_version"]) if "format_version" in files else 1
            if version > FORMAT_VERSION:
                raise FileFormatError(
                    f"{p}: signature format version {version} is newer than this trajsig "
                    f"understands ({FORMAT_VERSION})"
                )
            kw: dict[str, Any] = {c: z[c] for c in ("t", *CHANNELS)}
            for opt in ("speed", "start", "frame", *SE_CHANNELS):
                if opt in files:
                    kw[opt] = z[opt]
            kw["estimator"] = str(z["estimator"]) if "estimator" in files else "unknown"
            kw["params"] = json.loads(str(z["params_json"])) if "params_json" in files else {}
            kw["units"] = str(z["units"]) if "units" in files else "m"
            kw["lost_start"] = int(z["lost_start"]) if "lost_start" in files else 0
            kw["lost_end"] = int(z["lost_end"]) if "lost_end" in files else 0
            kw["flags"] = {k[len(_FLAG_PREFIX):]: z[k] for k in files if k.startswith(_FLAG_PREFIX)}
            kw["extras"] = {k[6:]: z[k] for k in files if k.startswith("extra_")}
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as e:
        raise FileFormatError(f"{p}: not a readable signature NPZ ({e})") from None
    try:
        return Signature(**kw)
    except ValueError as e:
        raise FileFormatError(f"{p}: {e}") from None


def load_signature(path: str | os.PathLike[str]) -> Signature:
    """Read a signature from ``.npz`` or ``.csv`` (chosen by extension)."""
    if Path(path).suffix.lower() == ".npz":
        return read_signature_npz(path)
    return read_signature_csv(path)


def save_signature(sig: Signature, path: str | os.PathLike[str]) -> None:
    """Write a signature as ``.npz`` or ``.csv`` (chosen by extension), atomically."""
    if Path(path).suffix.lower() == ".npz":
        write_signature_npz(sig, path)
    else:
        write_signature_csv(sig, path)
