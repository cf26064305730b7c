"""Sets of class models sharing one channel scaling, plus the DTW templates of recognition
(Wu & Li 2010, Sections 3.2 and 5)."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from trajsig.signature.classes.asinh_scaling import AsinhScaling
from trajsig.signature.classes.class_model import ClassModel, fit_class_model, fit_scaling, prepare_instances
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import Signature


# --------------------------------------------------------------------------------------------
# sets of class models (+ DTW templates)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Template:
    """A labelled training signature kept for DTW nearest-neighbour classification."""

    label: str
    name: str
    signature: Signature


@dataclass(frozen=True, eq=False)
class MotionTemplate:
    """A labelled training recording kept as unstandardised motion features (M, C) for
    position-based recognition (:mod:`~trajsig.signature.classes.motion_classifier`)."""

    label: str
    name: str
    features: np.ndarray


@dataclass(frozen=True, eq=False)
class ClassModelSet:
    """Per-label class models sharing one channel scaling, plus DTW templates.

    Attributes:
        models: label → :class:`ClassModel` (in training order).
        scaling: the shared channel scaling.
        templates: the training signatures with their labels (for DTW 1-NN).
        describe_options: how trajectories were described (estimator and options, JSON), so a
            query trajectory is described the same way.
        dtw_options: DTW matching options for the templates (JSON; read by ``signature.classes.classify``).
        metadata: free JSON (trajsig version, manifest, ...).
        motion_templates: training recordings as motion features (position-based recognition).
        recognition: how ``classify --method dtw`` recognises (JSON): ``{"features": "signature"}``
            for signature DTW, else the :class:`MotionClassifier` options (feature spec with its
            invariance, spreads, window) and ``up``, the learn-time default up direction.
    """

    models: Mapping[str, ClassModel]
    scaling: AsinhScaling
    templates: tuple[Template, ...] = ()
    describe_options: Mapping[str, Any] = field(default_factory=dict)
    dtw_options: Mapping[str, Any] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)
    motion_templates: tuple[MotionTemplate, ...] = ()
    recognition: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.models:
            raise InputError("a class-model set needs at least one class")
        object.__setattr__(self, "models", MappingProxyType(dict(self.models)))
        object.__setattr__(self, "templates", tuple(self.templates))
        object.__setattr__(self, "motion_templates", tuple(self.motion_templates))
        for name in ("describe_options", "dtw_options", "metadata", "recognition"):
            d = dict(getattr(self, name))
            json.dumps(d)
            object.__setattr__(self, name, MappingProxyType(d))

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.models)

    def model(self, label: str) -> ClassModel:
        """The model of ``label``; :class:`InputError` naming the known labels otherwise."""
        try:
            return self.models[label]
        except KeyError:
            known = ", ".join(list(self.models)[:10]) + (" ..." if len(self.models) > 10 else "")
            raise InputError(f"unknown label {label!r} (the model has {len(self.models)} classes: "
                             f"{known})") from None


JobMap = Callable[[Callable[[Any], ClassModel], list[Any]], list[ClassModel]]
"""``map_fn(fn, jobs)`` of :func:`fit_class_models`: ``[fn(job) for job in jobs]``, in order."""


def _fit_job(job: tuple[Sequence[Signature], str], **options: Any) -> ClassModel:
    """:func:`fit_class_model` of one (signatures, label) job (a top-level function: picklable)."""
    return fit_class_model(job[0], job[1], **options)


def fit_class_models(signatures: Sequence[Signature], labels: Sequence[str], *,
                     names: Sequence[str] | None = None, keep_templates: bool = True,
                     describe_options: Mapping[str, Any] | None = None,
                     dtw_options: Mapping[str, Any] | None = None,
                     metadata: Mapping[str, Any] | None = None,
                     motion_templates: Sequence[MotionTemplate] = (),
                     recognition: Mapping[str, Any] | None = None,
                     map_fn: JobMap | None = None,
                     **fit_options: Any) -> ClassModelSet:
    """Fit one :class:`ClassModel` per label with a shared channel scaling.

    ``fit_options`` go to :func:`fit_class_model` (``components``, ``normalise``, ``align``,
    ``n_points``, ...); ``n_points`` defaults to the median described length over all instances.
    ``map_fn(fn, jobs)`` returns ``[fn(job) for job in jobs]`` in order, e.g. on a cluster
    (``fn`` is picklable); default: in this process. Each class's fit is seeded on its own,
    so the models do not depend on where they were fitted.
    """
    if len(signatures) != len(labels):
        raise InputError(f"{len(signatures)} signatures but {len(labels)} labels")
    if names is not None and len(names) != len(signatures):
        raise InputError(f"{len(signatures)} signatures but {len(names)} names")
    if not signatures:
        raise InputError("no training signatures")
    normalise = fit_options.get("normalise", "length")
    n_points = fit_options.pop("n_points", None)
    insts, n_points = prepare_instances(
        signatures, normalise, n_points,
        list(names) if names is not None else [f"instance {i}" for i in range(len(signatures))])
    scaling = fit_scaling(insts)
    order: dict[str, list[int]] = {}
    for i, lab in enumerate(labels):
        order.setdefault(str(lab), []).append(i)
    fit = functools.partial(_fit_job, scaling=scaling, n_points=n_points, **fit_options)
    jobs = [([signatures[i] for i in idx], lab) for lab, idx in order.items()]
    fitted = map_fn(fit, jobs) if map_fn is not None else [fit(job) for job in jobs]
    models = {lab: m for (_, lab), m in zip(jobs, fitted, strict=True)}
    templates: tuple[Template, ...] = ()
    if keep_templates:
        templates = tuple(Template(str(lab), names[i] if names is not None else str(i), signatures[i])
                          for i, lab in enumerate(labels))
    return ClassModelSet(models=models, scaling=scaling, templates=templates,
                         describe_options=describe_options or {}, dtw_options=dtw_options or {},
                         motion_templates=tuple(motion_templates), recognition=recognition or {},
                         metadata=metadata or {})
