"""Recognition of a motion by its signature: DTW nearest neighbours and class-model likelihood.

* **DTW k-NN** (:class:`DTWClassifier`): the query's DTW features (``signature.matching.dtw_cost``:
  arc-length-normalised, signed-sqrt derivatives, per-channel robust scales fitted over the
  *training* templates) are matched against every template with ``signature.matching.dtw_search.knn``
  (LB_Keogh-style lower bounds + early abandoning, exact), symmetric2 steps, a Sakoe–Chiba
  window of ``window`` × the query length (default 10 %), ranked by ū = 2u/(P+Q). Optionally
  (``arc_resample=True``) every signature is first resampled to uniform arc length
  (``signature.matching.dtw_cost.resample_arc_length``, same sample count), so the band follows shape
  rather than timing; per-channel ``weights`` (for example (1, 0, 0, 0): κ only) come from the
  channel scaling. Both are off by default (all four channels, time samples). With k = 1
  the label is the nearest template's; with k > 1 the majority, ties to the nearest. The score
  is the nearest template's ū (lower = closer).
* **Likelihood** (:func:`classify_likelihood`): the class whose GMM gives the query's prepared
  rows the highest mean log-density (``ClassModel.log_likelihood``; all models of a set share
  one channel scaling, so the densities are comparable). The score is that mean log-density
  per row (higher = more typical).

Samples whose four channels are all undefined (the estimator's lost ends) are dropped before
DTW; NaN τ channels stay NaN and are handled by the DTW kernel (dropped, weights renormalised).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from trajsig.signature.classes.model_set import ClassModelSet
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.describe_path import describe_trajectory
from trajsig.signature.estimation.options import DescribeOptions, GapPolicy
from trajsig.signature.matching.dtw_cost import (
    FeatureScaling,
    fit_channel_scaling,
    resample_arc_length,
    signature_features,
)
from trajsig.signature.matching.dtw_search import TemplateSet, build_templates, knn
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

METHODS = ("dtw", "likelihood")
DEFAULT_WINDOW = 0.1


@dataclass(frozen=True, eq=False)
class Prediction:
    """A classification.

    Attributes:
        label: the predicted class.
        score: DTW: ū to the nearest template (lower = closer); likelihood: mean log-density
            per row under the predicted class (higher = more typical).
        method: ``"dtw"`` or ``"likelihood"``.
        neighbour: DTW: the nearest template's name; likelihood: None.
        scores: DTW: ū of the k nearest templates' classes (best per class); likelihood: the
            mean log-density of every class.
    """

    label: str
    score: float
    method: str
    neighbour: str | None = None
    scores: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "scores", MappingProxyType(dict(self.scores)))


def dtw_options(signatures: Sequence[Signature], *, window: float = DEFAULT_WINDOW, k: int = 1,
                base: FeatureScaling | None = None, arc_resample: bool = False) -> dict[str, Any]:
    """DTW matching options for a template set: the channel scaling fitted over ``signatures``
    (``fit_channel_scaling``, arc-length normalised; ``base`` sets derivative treatment, bound
    and channel weights), the window fraction, k and ``arc_resample`` (JSON). With
    ``arc_resample`` the scales are fitted on the arc-length-resampled signatures."""
    if not 0.0 < window <= 1.0:
        raise InputError(f"DTW window must be a fraction of the query length in (0, 1], got {window}")
    if k < 1:
        raise InputError(f"k must be at least 1, got {k}")
    sigs = [_resampled(s) for s in signatures] if arc_resample else list(signatures)
    sc = fit_channel_scaling(sigs, base=base or FeatureScaling(length="arc"))
    return {"scaling": sc.to_dict(), "window": float(window), "k": int(k), "step": "symmetric2",
            "arc_resample": bool(arc_resample)}


def _resampled(sig: Signature) -> Signature:
    """``sig`` uniformly resampled in arc length; ``sig`` itself when it cannot be (no finite
    speed at every sample, or zero length)."""
    try:
        return resample_arc_length(sig)
    except InputError:
        return sig


def _rows(feats: np.ndarray) -> np.ndarray:
    keep = ~np.isnan(feats).all(axis=1)
    return feats[keep]


@dataclass(frozen=True, eq=False)
class DTWClassifier:
    """DTW k-NN over packed template features (build with :meth:`from_models`)."""

    templates: TemplateSet
    names: tuple[str, ...]
    scaling: FeatureScaling
    window: float = DEFAULT_WINDOW
    k: int = 1
    step: str = "symmetric2"
    arc_resample: bool = False

    @classmethod
    def from_models(cls, models: ClassModelSet, *, window: float | None = None, k: int | None = None
                    ) -> DTWClassifier:
        """Templates and DTW options of a :class:`ClassModelSet` (``window``/``k`` override)."""
        if not models.templates:
            raise InputError("the model holds no DTW templates (learn with templates kept)")
        opts = dict(models.dtw_options)
        sigs = [t.signature for t in models.templates]
        sc = (FeatureScaling.from_dict(opts["scaling"]) if "scaling" in opts
              else fit_channel_scaling(sigs, base=FeatureScaling(length="arc")))
        win = float(opts.get("window", DEFAULT_WINDOW)) if window is None else window
        return cls.from_signatures(sigs, [t.label for t in models.templates],
                                   [t.name for t in models.templates], scaling=sc, window=win,
                                   k=int(opts.get("k", 1)) if k is None else k,
                                   step=str(opts.get("step", "symmetric2")),
                                   arc_resample=bool(opts.get("arc_resample", False)))

    @classmethod
    def from_signatures(cls, signatures: Sequence[Signature], labels: Sequence[str],
                        names: Sequence[str] | None = None, *, scaling: FeatureScaling | None = None,
                        window: float = DEFAULT_WINDOW, k: int = 1, step: str = "symmetric2",
                        arc_resample: bool = False) -> DTWClassifier:
        """Templates from labelled signatures (scaling fitted over them unless given; with
        ``arc_resample`` each is first resampled to uniform arc length)."""
        if len(signatures) != len(labels):
            raise InputError(f"{len(signatures)} templates but {len(labels)} labels")
        if not 0.0 < window <= 1.0:
            raise InputError(f"DTW window must be a fraction in (0, 1], got {window}")
        if arc_resample:
            signatures = [_resampled(s) for s in signatures]
        sc = scaling or fit_channel_scaling(signatures, base=FeatureScaling(length="arc"))
        feats = []
        for i, s in enumerate(signatures):
            f = _rows(signature_features(s, sc))
            if f.shape[0] < 2:
                raise InputError(f"template {names[i] if names else i} has fewer than 2 described samples")
            feats.append(f)
        ts = build_templates(feats, [str(x) for x in labels])
        return cls(ts, tuple(names) if names is not None else tuple(str(i) for i in range(len(feats))),
                   sc, float(window), int(k), step, bool(arc_resample))

    def features(self, sig: Signature) -> np.ndarray:
        """(P, 4) DTW features of a query (all-NaN samples dropped; arc-length resampled first
        when the classifier is)."""
        f = _rows(signature_features(_resampled(sig) if self.arc_resample else sig, self.scaling))
        if f.shape[0] < 2:
            raise InputError("the query signature has fewer than 2 described samples")
        return f

    def classify(self, sig: Signature) -> Prediction:
        """Label of the k nearest templates (module doc)."""
        q = self.features(sig)
        win = max(1, round(self.window * q.shape[0])) if self.window < 1.0 else None
        k = min(self.k, len(self.templates))
        res = knn(q, self.templates, k, step=self.step, window=win,
                  weights=np.asarray(self.scaling.weights))
        labels = res.labels or ()
        best: dict[str, float] = {}
        votes: dict[str, int] = {}
        for lab, d in zip(labels, res.distances, strict=True):
            best.setdefault(lab, float(d))
            votes[lab] = votes.get(lab, 0) + 1
        top = max(votes.values())
        label = min((lab for lab, v in votes.items() if v == top), key=lambda lab: best[lab])
        return Prediction(label=label, score=float(res.distances[0]), method="dtw",
                          neighbour=self.names[int(res.indices[0])], scores=best)


def class_log_likelihoods(sig: Signature, models: ClassModelSet) -> dict[str, float]:
    """Mean log-density per row of ``sig`` under every class model of the set."""
    out: dict[str, float] = {}
    cache: dict[tuple[int, str, int], tuple[np.ndarray, np.ndarray]] = {}
    for label, m in models.models.items():
        key = (m.n_points, m.normalise, id(m.scaling))
        if m.aligned:
            rows = m.rows(sig)
        else:
            if key not in cache:
                cache[key] = m.rows(sig)
            rows = cache[key]
        out[label] = float(np.mean(m.log_density(*rows)))
    return out


def classify_likelihood(sig: Signature, models: ClassModelSet) -> Prediction:
    """The class whose model gives ``sig`` the highest mean log-density per row."""
    scores = class_log_likelihoods(sig, models)
    label = max(scores, key=lambda lab: scores[lab])
    return Prediction(label=label, score=scores[label], method="likelihood", scores=scores)


def describe_for_class(traj: Trajectory, options: DescribeOptions | None = None) -> Signature:
    """Describe a trajectory for class modelling / recognition: the one describe path
    (:func:`signature.estimation.describe_path.describe_trajectory`: smooth → longest segment
    between gaps longer than ``max_gap`` → describe; a fixed polyfit window longer than that
    segment is shortened). Raises ``InputError``/``TooShortError`` if nothing can be described.
    """
    opts = (options or DescribeOptions()).replace(gaps=GapPolicy.LONGEST)
    return describe_trajectory(traj, opts)[0]


def describe_like(traj: Trajectory, models: ClassModelSet) -> Signature:
    """Describe a query trajectory with the estimator and options the models were learnt with."""
    return describe_for_class(traj, DescribeOptions.from_json(models.describe_options))


def classify(sig: Signature, models: ClassModelSet, method: str = "dtw",
             dtw_classifier: DTWClassifier | None = None) -> Prediction:
    """Classify a signature by ``method`` (``"dtw"`` or ``"likelihood"``); pass a prebuilt
    ``dtw_classifier`` when classifying many queries."""
    if method == "likelihood":
        return classify_likelihood(sig, models)
    if method == "dtw":
        return (dtw_classifier or DTWClassifier.from_models(models)).classify(sig)
    raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
