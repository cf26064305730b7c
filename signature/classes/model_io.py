"""Class-model files: one NPZ holding a :class:`~trajsig.signature.classes.model_set.ClassModelSet`
as plain arrays and JSON strings — never pickles (docs/formats.md)."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
from trajsig.signature.atomic import atomic_path
from trajsig.signature.classes.asinh_scaling import AsinhScaling
from trajsig.signature.classes.class_model import MODEL_FORMAT, MODEL_FORMAT_VERSION, ClassModel
from trajsig.signature.classes.model_check import check_model_npz
from trajsig.signature.classes.model_set import ClassModelSet, MotionTemplate, Template
from trajsig.signature.errors import FileFormatError
from trajsig.signature.signature_type import Signature

# --------------------------------------------------------------------------------------------
# NPZ files (no pickles)
# --------------------------------------------------------------------------------------------
_MODEL_SCALARS = ("normalise", "n_points", "aligned", "n_instances", "duration_mean", "duration_std",
                  "length_mean", "length_std", "imputed_fraction", "train_log_likelihood",
                  "se_weighting")


def _json_float(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)


def save_models(models: ClassModelSet, path: str | os.PathLike[str]) -> None:
    """Write a :class:`ClassModelSet` to an NPZ atomically (plain arrays and JSON strings)."""
    arrays: dict[str, np.ndarray] = {
        "format": np.array(MODEL_FORMAT), "format_version": np.array(MODEL_FORMAT_VERSION),
        "labels": np.array(list(models.models), dtype=str),
        "scaling_x0": models.scaling.x0,
        "meta_json": np.array(json.dumps({
            "describe_options": dict(models.describe_options), "dtw_options": dict(models.dtw_options),
            "metadata": dict(models.metadata), "scaling": models.scaling.to_dict(),
            "recognition": dict(models.recognition),
        }, sort_keys=True)),
    }
    for i, m in enumerate(models.models.values()):
        p = f"m{i}_"
        arrays[p + "weights"] = m.weights
        arrays[p + "means"] = m.means
        arrays[p + "covariances"] = m.covariances
        arrays[p + "reference"] = m.reference
        arrays[p + "k_values"] = m.k_values
        arrays[p + "bic"] = m.bic
        if m.start is not None:
            arrays[p + "start"] = m.start
        if m.frame is not None:
            arrays[p + "frame"] = m.frame
        if not np.allclose(m.scaling.x0, models.scaling.x0, rtol=0, atol=0):
            arrays[p + "scaling_x0"] = m.scaling.x0
        scal = {k: getattr(m, k) for k in _MODEL_SCALARS}
        scal = {k: (_json_float(v) if isinstance(v, float) else v) for k, v in scal.items()}
        arrays[p + "json"] = np.array(json.dumps({"label": m.label, **scal}, sort_keys=True))
    if models.templates:
        sigs = [tp.signature for tp in models.templates]
        lens = np.array([len(s) for s in sigs], dtype=np.int64)
        arrays["tmpl_labels"] = np.array([tp.label for tp in models.templates], dtype=str)
        arrays["tmpl_names"] = np.array([tp.name for tp in models.templates], dtype=str)
        arrays["tmpl_offsets"] = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        arrays["tmpl_t"] = np.concatenate([s.t for s in sigs])
        cols = []
        for s in sigs:
            speed = s.speed if s.speed is not None else np.full(len(s), np.nan)
            cols.append(np.column_stack([s.kappa, s.kappa_s, s.tau, s.tau_s, speed]))
        arrays["tmpl_values"] = np.vstack(cols)
        arrays["tmpl_has_speed"] = np.array([s.speed is not None for s in sigs])
        arrays["tmpl_estimator"] = np.array([s.estimator for s in sigs], dtype=str)
    if models.motion_templates:
        mt = models.motion_templates
        lens = np.array([tp.features.shape[0] for tp in mt], dtype=np.int64)
        arrays["mtmpl_labels"] = np.array([tp.label for tp in mt], dtype=str)
        arrays["mtmpl_names"] = np.array([tp.name for tp in mt], dtype=str)
        arrays["mtmpl_offsets"] = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        arrays["mtmpl_values"] = np.vstack([tp.features for tp in mt])
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def load_models(path: str | os.PathLike[str]) -> ClassModelSet:
    """Read a class-model NPZ written by :func:`save_models` (never unpickles).

    Raises :class:`FileFormatError` naming the file if it is missing, not a class-model file, or
    of another format version.
    """
    p = Path(path)
    if not p.exists():
        raise FileFormatError(f"{p}: no such model file")
    # every field's type and shape (model_check.py), before any use
    check_model_npz(p, MODEL_FORMAT, MODEL_FORMAT_VERSION)
    try:
        with np.load(p, allow_pickle=False) as z:
            files = set(z.files)
            if "format" not in files or str(z["format"]) != MODEL_FORMAT:
                raise FileFormatError(f"{p}: not a trajsig class-model file (no '{MODEL_FORMAT}' marker)")
            version = int(z["format_version"]) if "format_version" in files else -1
            if version != MODEL_FORMAT_VERSION:
                raise FileFormatError(
                    f"{p}: class-model format version {version}; this trajsig reads version "
                    f"{MODEL_FORMAT_VERSION} (re-run 'trajsig learn' with this version)")
            meta = json.loads(str(z["meta_json"]))
            scaling = AsinhScaling(z["scaling_x0"])
            models: dict[str, ClassModel] = {}
            for i, lab in enumerate(z["labels"]):
                pre = f"m{i}_"
                sc = json.loads(str(z[pre + "json"]))
                label = sc.pop("label", str(lab))
                sc = {k: (float("nan") if v is None else v) for k, v in sc.items()}
                models[label] = ClassModel(
                    label=label, weights=z[pre + "weights"], means=z[pre + "means"],
                    covariances=z[pre + "covariances"],
                    scaling=AsinhScaling(z[pre + "scaling_x0"]) if pre + "scaling_x0" in files else scaling,
                    reference=z[pre + "reference"], k_values=z[pre + "k_values"], bic=z[pre + "bic"],
                    start=z[pre + "start"] if pre + "start" in files else None,
                    frame=z[pre + "frame"] if pre + "frame" in files else None, **sc)
            templates: list[Template] = []
            if "tmpl_offsets" in files:
                off = z["tmpl_offsets"]
                tt, vals = z["tmpl_t"], z["tmpl_values"]
                has_speed, est = z["tmpl_has_speed"], z["tmpl_estimator"]
                for k, (lab, name) in enumerate(zip(z["tmpl_labels"], z["tmpl_names"], strict=True)):
                    sl = slice(int(off[k]), int(off[k + 1]))
                    v = vals[sl]
                    sig = Signature(t=tt[sl], kappa=v[:, 0], kappa_s=v[:, 1], tau=v[:, 2], tau_s=v[:, 3],
                                    speed=v[:, 4] if has_speed[k] else None, estimator=str(est[k]))
                    templates.append(Template(str(lab), str(name), sig))
            motion: list[MotionTemplate] = []
            if "mtmpl_offsets" in files:
                off, vals = z["mtmpl_offsets"], z["mtmpl_values"]
                for k, (lab, name) in enumerate(zip(z["mtmpl_labels"], z["mtmpl_names"], strict=True)):
                    motion.append(MotionTemplate(str(lab), str(name),
                                                 np.array(vals[int(off[k]):int(off[k + 1])])))
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such model file") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError, zipfile.BadZipFile,
            EOFError) as e:
        raise FileFormatError(f"{p}: not a readable class-model file ({type(e).__name__})") from None
    return ClassModelSet(models=models, scaling=scaling, templates=tuple(templates),
                         describe_options=meta.get("describe_options", {}),
                         dtw_options=meta.get("dtw_options", {}), metadata=meta.get("metadata", {}),
                         motion_templates=tuple(motion), recognition=meta.get("recognition", {}))
