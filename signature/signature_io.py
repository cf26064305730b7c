"""Signature files: CSV (``t,kappa,kappa_s,tau,tau_s[,speed]``, the optional standard-error
columns ``kappa_se,kappa_s_se,tau_se,tau_s_se,speed_se``, then 0/1 flag columns) and NPZ.

The NPZ holds the same columns as arrays plus metadata (estimator and parameters as JSON, units,
start point, initial Frenet frame, lost end samples, flags, extras) and is read with
``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from trajsig.signature.csv_io import numeric_csv_bytes, write_numeric_csv
from trajsig.signature.errors import FileFormatError
from trajsig.signature.limits import MAX_ABS_VALUE, max_samples
from trajsig.signature.npz_io import (
    NpzSchema,
    any_plain,
    int_scalar,
    load_npz,
    real_array,
    real_vector,
    scalar,
    text_scalar,
)
from trajsig.signature.signature_type import CHANNELS, SE_CHANNELS, Signature
from trajsig.signature.trajectory_io import check_times, check_values, read_csv_table

from trajsig._fileio import atomic_path

FORMAT_VERSION = 1
_FLAG_PREFIX = "flag_"


def _csv_parts(sig: Signature) -> tuple[list[str], list[np.ndarray], dict[str, np.ndarray]]:
    names = ["t", *CHANNELS]
    cols = [sig.t, *(getattr(sig, c) for c in CHANNELS)]
    if sig.speed is not None:
        names.append("speed")
        cols.append(sig.speed)
    for name in SE_CHANNELS:
        if getattr(sig, name) is not None:
            names.append(name)
            cols.append(getattr(sig, name))
    return names, cols, {_FLAG_PREFIX + k: v for k, v in sig.flags.items()}


def signature_csv_text(sig: Signature) -> str:
    """CSV text: ``t,kappa,kappa_s,tau,tau_s`` [``,speed``] then ``flag_<name>`` columns."""
    return numeric_csv_bytes(*_csv_parts(sig)).decode("utf-8")


def write_signature_csv(sig: Signature, path: str | os.PathLike[str]) -> None:
    """Write a signature CSV atomically (the pose and metadata need the NPZ)."""
    write_numeric_csv(path, *_csv_parts(sig))


def _check_channels(arrays: dict[str, np.ndarray], source: str, row_offset: int, what: str) -> None:
    check_times(arrays["t"], source, row_offset=row_offset, what=what)
    for c in (*CHANNELS, "speed"):  # standard errors (*_se) may legitimately be infinite
        if c in arrays and arrays[c] is not None:
            check_values(c, arrays[c], source, row_offset=row_offset, what=what)


def read_signature_csv(path: str | os.PathLike[str]) -> Signature:
    """Read a signature CSV (no pose: reproduction then starts at the origin, identity frame)."""
    table = read_csv_table(path, ("t", *CHANNELS))
    _check_channels(table, str(path), 2, "line")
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


SIGNATURE_NPZ_SCHEMA = NpzSchema(
    "signature NPZ",
    required={"t": real_vector(), **{c: real_vector() for c in CHANNELS}},
    optional={"speed": real_vector(), "start": real_array(shape=(3,)), "frame": real_array(shape=(3, 3)),
              "estimator": text_scalar(), "params_json": text_scalar(), "units": text_scalar(),
              "lost_start": int_scalar(), "lost_end": int_scalar(), "format_version": int_scalar(),
              **{n: real_vector() for n in SE_CHANNELS}},
    prefixes={_FLAG_PREFIX: real_vector(), "extra_": any_plain()},
)
"""Every field of a signature NPZ with its type and shape (the one place they are checked)."""


def read_signature_npz(path: str | os.PathLike[str]) -> Signature:
    """Read a signature NPZ written by :func:`write_signature_npz` (never unpickles)."""
    p = Path(path)
    z = load_npz(p, SIGNATURE_NPZ_SCHEMA)
    version = int(scalar(z, "format_version", 1))  # type: ignore[arg-type]
    if version > FORMAT_VERSION:
        raise FileFormatError(
            f"{p}: signature format version {version} is newer than this trajsig "
            f"understands ({FORMAT_VERSION})"
        )
    n = z["t"].shape[0]
    for c in (*CHANNELS, "speed", *SE_CHANNELS, *(k for k in z if k.startswith(_FLAG_PREFIX))):
        if c in z and z[c].shape[0] != n:
            raise FileFormatError(f"{p}: field {c!r} has {z[c].shape[0]} values for {n} times")
    kw: dict[str, Any] = {c: z[c].astype(np.float64) for c in ("t", *CHANNELS)}
    for opt in ("speed", "start", "frame", *SE_CHANNELS):
        if opt in z:
            kw[opt] = z[opt].astype(np.float64)
    _check_channels(kw, str(p), 0, "sample")
    for opt in ("start", "frame"):
        if opt in kw and not (np.all(np.isfinite(kw[opt])) and np.all(np.abs(kw[opt]) <= MAX_ABS_VALUE)):
            raise FileFormatError(f"{p}: field {opt!r} must be finite and within ±{MAX_ABS_VALUE:g}")
    kw["estimator"] = str(scalar(z, "estimator", "unknown"))
    params_text = str(scalar(z, "params_json", "{}"))
    try:
        params = json.loads(params_text)
    except (json.JSONDecodeError, RecursionError):
        raise FileFormatError(f"{p}: field 'params_json' is not valid JSON") from None
    if not isinstance(params, dict):
        raise FileFormatError(f"{p}: field 'params_json' must be a JSON object, got {type(params).__name__}")
    kw["params"] = params
    kw["units"] = str(scalar(z, "units", "m"))
    for k in ("lost_start", "lost_end"):
        v = int(scalar(z, k, 0))  # type: ignore[arg-type]
        if not 0 <= v <= max_samples():
            raise FileFormatError(f"{p}: field {k!r} must be a sample count, got {v}")
        kw[k] = v
    kw["flags"] = {k[len(_FLAG_PREFIX):]: z[k] for k in z if k.startswith(_FLAG_PREFIX)}
    kw["extras"] = {k[6:]: z[k] for k in z if k.startswith("extra_")}
    try:
        return Signature(**kw)
    except (ValueError, TypeError) as e:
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
