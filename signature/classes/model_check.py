"""The schema of class-model NPZ files (``trajsig learn``), checked before they are used.

:func:`check_model_npz` reads the file with :func:`trajsig.signature.npz_io.load_npz` (no pickles,
declared sizes checked before loading) and verifies every field's type and shape and the JSON
metadata's structure, so a tampered or truncated model is one line naming the file and the
field ("field 'meta_json' must be a JSON object") rather than a Python error from deep inside
the loader. :func:`trajsig.signature.classes.class_model.load_models` calls it first.
"""

from __future__ import annotations

import json
import os
import re
from typing import Any

import numpy as np
from trajsig.signature.errors import FileFormatError
from trajsig.signature.npz_io import (
    Field,
    NpzSchema,
    any_plain,
    int_scalar,
    load_npz,
    real_array,
    text_scalar,
)

MODEL_SCHEMA = NpzSchema(
    "class-model NPZ",
    required={},
    optional={"format": text_scalar(), "format_version": int_scalar(), "meta_json": text_scalar(),
              "scaling_x0": real_array(ndim=1), "labels": Field("U", 1, what="a 1-D array of text")},
    prefixes={"m": any_plain(), "tmpl_": any_plain()},
)
_MOTION = {
    "mtmpl_offsets": Field("iu", 1, what="a 1-D array of integers"), "mtmpl_values": real_array(ndim=2),
    "mtmpl_labels": Field("U", 1, what="a 1-D array of text"),
    "mtmpl_names": Field("U", 1, what="a 1-D array of text"),
}
_MODEL = re.compile(r"^m(\d+)_(.+)$")
_PER_MODEL = {
    "json": text_scalar(), "weights": real_array(ndim=1), "means": real_array(ndim=2),
    "covariances": real_array(ndim=3), "scaling_x0": real_array(ndim=1), "reference": real_array(ndim=2),
    "k_values": real_array(ndim=1), "bic": real_array(ndim=1), "start": real_array(shape=(3,)),
    "frame": real_array(shape=(3, 3)),
}
_REQUIRED_PER_MODEL = ("json", "weights", "means", "covariances", "reference", "k_values", "bic")
_TEMPLATES = {
    "tmpl_offsets": Field("iu", 1, what="a 1-D array of integers"), "tmpl_t": real_array(ndim=1),
    "tmpl_values": real_array(cols=5), "tmpl_has_speed": Field("biu", 1, what="a 1-D array of flags"),
    "tmpl_estimator": Field("U", 1, what="a 1-D array of text"),
    "tmpl_labels": Field("U", 1, what="a 1-D array of text"),
    "tmpl_names": Field("U", 1, what="a 1-D array of text"),
}


def _json_object(src: str, key: str, text: str) -> dict[str, Any]:
    try:
        v = json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise FileFormatError(f"{src}: field {key!r} is not valid JSON") from None
    if not isinstance(v, dict):
        raise FileFormatError(f"{src}: field {key!r} must be a JSON object, got {type(v).__name__}")
    return v


def check_model_npz(path: str | os.PathLike[str], marker: str, version: int) -> None:
    """Raise :class:`FileFormatError` unless ``path`` is a structurally valid class-model NPZ
    with the format ``marker`` and format ``version``."""
    src = str(path)
    z = load_npz(path, MODEL_SCHEMA)
    if "format" not in z or str(z["format"].item()) != marker:
        raise FileFormatError(f"{src}: not a trajsig class-model file (no '{marker}' marker)")
    got = int(z["format_version"].item()) if "format_version" in z else -1
    if got != version:
        raise FileFormatError(f"{src}: class-model format version {got}; this trajsig reads version "
                              f"{version} (re-run 'trajsig learn' with this version)")
    missing = [k for k in ("meta_json", "scaling_x0", "labels") if k not in z]
    if missing:
        raise FileFormatError(f"{src}: not a complete class-model file (missing {','.join(missing)})")
    meta = _json_object(src, "meta_json", str(z["meta_json"].item()))
    for k in ("describe_options", "dtw_options", "metadata"):
        if k in meta and not isinstance(meta[k], dict):
            raise FileFormatError(f"{src}: meta_json.{k} must be a JSON object")
    n_labels = z["labels"].shape[0]
    per: dict[int, dict[str, np.ndarray]] = {}
    for key, arr in z.items():
        m = _MODEL.match(key)
        if m:
            per.setdefault(int(m.group(1)), {})[m.group(2)] = arr
            fld = _PER_MODEL.get(m.group(2))
            if fld is not None:
                fld.check(src, key, arr.dtype, arr.shape)
        elif key in _TEMPLATES:
            _TEMPLATES[key].check(src, key, arr.dtype, arr.shape)
        elif key in _MOTION:
            _MOTION[key].check(src, key, arr.dtype, arr.shape)
    for i in range(n_labels):
        have = per.get(i, {})
        missing = [f"m{i}_{k}" for k in _REQUIRED_PER_MODEL if k not in have]
        if missing:
            raise FileFormatError(f"{src}: not a complete class-model file (missing {','.join(missing)})")
        sc = _json_object(src, f"m{i}_json", str(have["json"].item()))
        if "label" in sc and not isinstance(sc["label"], str):
            raise FileFormatError(f"{src}: field 'm{i}_json' has a non-text label")
        k_comp, dim = have["means"].shape
        if have["weights"].shape != (k_comp,) or have["covariances"].shape != (k_comp, dim, dim):
            shapes = f"{have['weights'].shape}, {have['means'].shape}, {have['covariances'].shape}"
            raise FileFormatError(f"{src}: model {i}: shapes of weights, means, covariances disagree "
                                  f"({shapes})")
        for name in ("weights", "means", "covariances"):
            if not np.all(np.isfinite(have[name])):
                raise FileFormatError(f"{src}: field 'm{i}_{name}' has NaN or infinite values")
    if "tmpl_offsets" in z:
        missing = [k for k in _TEMPLATES if k not in z]
        if missing:
            raise FileFormatError(f"{src}: incomplete templates (missing {','.join(missing)})")
        off = z["tmpl_offsets"].astype(np.int64)
        n_t = z["tmpl_labels"].shape[0]
        n_rows = z["tmpl_t"].shape[0]
        if (off.shape[0] != n_t + 1 or off[0] != 0 or off[-1] != n_rows or np.any(np.diff(off) < 0)
                or z["tmpl_values"].shape[0] != n_rows):
            raise FileFormatError(f"{src}: template offsets do not match the template arrays")
        for k in ("tmpl_names", "tmpl_has_speed", "tmpl_estimator"):
            if z[k].shape[0] != n_t:
                raise FileFormatError(f"{src}: field {k!r} has {z[k].shape[0]} entries for {n_t} templates")
    _check_motion_templates(src, z)


def _check_motion_templates(src: str, z: dict[str, np.ndarray]) -> None:
    """The recognition templates (``mtmpl_*``): complete, offsets matching the packed values,
    finite values, one label and name per template."""
    if "mtmpl_offsets" not in z:
        return
    missing = [k for k in _MOTION if k not in z]
    if missing:
        raise FileFormatError(f"{src}: incomplete recognition templates (missing {','.join(missing)})")
    off = z["mtmpl_offsets"].astype(np.int64)
    n_t = z["mtmpl_labels"].shape[0]
    if (off.shape[0] != n_t + 1 or off[0] != 0 or off[-1] != z["mtmpl_values"].shape[0]
            or np.any(np.diff(off) < 2) or z["mtmpl_names"].shape[0] != n_t):
        raise FileFormatError(f"{src}: recognition template offsets do not match the template arrays")
    if not np.all(np.isfinite(z["mtmpl_values"])):
        raise FileFormatError(f"{src}: field 'mtmpl_values' has NaN or infinite values")
