"""Recognition of a recorded motion from its positions, invariant by construction to translation
and — by choice — to rotations about the vertical (``yaw``) or to all rotations (``rotation``)
(docs/matching.md, "Invariance").

:class:`MotionClassifier` is DTW 1-NN over :mod:`~trajsig.signature.matching.motion_features`
features standardised by spreads fitted on the training set:

- ``invariance="none"``: plain DTW (:func:`~trajsig.signature.matching.dtw_search.knn`);
- ``"yaw"``/``"rotation"`` with position channels: rotation-aligned DTW, exact search with
  rotation-invariant lower bounds (:mod:`~trajsig.signature.matching.rotation_dtw`);
- ``features="invariant"``: plain DTW over channels that are invariant already.

Symmetric2 steps, a Sakoe–Chiba band of ``window`` × the query length, ranked by ū = 2u/(P+Q)
(Wu & Li 2010, Eq. 15).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from trajsig.signature.classes.classify import Prediction
from trajsig.signature.errors import InputError
from trajsig.signature.matching.dtw_search import TemplateSet, build_templates, knn
from trajsig.signature.matching.motion_features import FeatureSpec, fit_standardisation, motion_channels
from trajsig.signature.matching.rotation_dtw import AlignedTemplates, aligned_nearest, build_aligned_templates

TUNED_SPECS = {
    "yaw": FeatureSpec(features="position", invariance="yaw", n_points=32, smooth=1.0),
    "none": FeatureSpec(features="position+invariant", invariance="none", n_points=32),
    "rotation": FeatureSpec(features="position+invariant", invariance="rotation", n_points=32),
}
"""Best settings per invariance, chosen by leave-one-subject-out cross-validation over training
subjects only (``bench/recog_tuning.py`` → ``bench/results/recog_tuning.md``)."""
DEFAULT_SPEC = TUNED_SPECS["yaw"]
"""The default of ``trajsig learn``: the best by the tuning's objective (as recorded *and* with
the camera turned about the vertical; docs/matching.md)."""
DEFAULT_WINDOW = 0.1


@dataclass(frozen=True)
class Recording:
    """A recorded motion: t (N,) in s, xyz (N, 3) in L (NaN rows lost), up (3,) or None (+y)."""

    t: np.ndarray
    xyz: np.ndarray
    up: tuple[float, float, float] | None = None


def recording_features(rec: Recording, spec: FeatureSpec) -> np.ndarray:
    """Unstandardised features (M, C) of a recording (``motion_channels``)."""
    return motion_channels(rec.t, rec.xyz, rec.up, spec)


@dataclass(frozen=True, eq=False)
class MotionClassifier:
    """DTW 1-NN over standardised motion features (module docstring).

    Attributes
    ----------
    spec : FeatureSpec
    scale : ndarray, shape (C,)
        Training-set spreads dividing each channel.
    window : float
        Band half-width as a fraction of the query length (1: no band).
    templates : TemplateSet or AlignedTemplates
        Standardised template features.
    names : tuple of str
    """

    spec: FeatureSpec
    scale: np.ndarray
    window: float
    templates: TemplateSet | AlignedTemplates
    names: tuple[str, ...]

    @property
    def alignment(self) -> str | None:
        """``"yaw"``/``"rotation"`` when the search fits a rotation per pair, else None."""
        if self.spec.n_rotated and self.spec.invariance != "none":
            return self.spec.invariance
        return None

    @classmethod
    def from_features(cls, features: Sequence[np.ndarray], labels: Sequence[str],
                      names: Sequence[str] | None = None, *, spec: FeatureSpec = DEFAULT_SPEC,
                      window: float = DEFAULT_WINDOW, scale: np.ndarray | None = None) -> MotionClassifier:
        """Templates from unstandardised features (spreads fitted over them unless ``scale``).

        Raises
        ------
        InputError
            Mismatched counts, a bad window, or no templates.
        """
        if len(features) != len(labels):
            raise InputError(f"{len(features)} templates but {len(labels)} labels")
        if not 0.0 < window <= 1.0:
            raise InputError(f"DTW window must be a fraction in (0, 1], got {window}")
        if not features:
            raise InputError("no templates")
        sc = (fit_standardisation(list(features), spec.n_rotated) if scale is None
              else np.asarray(scale, float))
        feats = [np.asarray(f, float) / sc for f in features]
        labs = [str(x) for x in labels]
        probe = cls(spec, sc, float(window), build_templates(feats[:1], labs[:1]), ())
        ts = (build_aligned_templates(feats, labs, probe.alignment) if probe.alignment
              else build_templates(feats, labs))
        nm = tuple(names) if names is not None else tuple(str(i) for i in range(len(feats)))
        return cls(spec, sc, float(window), ts, nm)

    @classmethod
    def fit(cls, recordings: Sequence[Recording], labels: Sequence[str],
            names: Sequence[str] | None = None, *, spec: FeatureSpec = DEFAULT_SPEC,
            window: float = DEFAULT_WINDOW) -> MotionClassifier:
        """Templates from labelled recordings (see :meth:`from_features`)."""
        return cls.from_features([recording_features(r, spec) for r in recordings], labels, names,
                                 spec=spec, window=window)

    def options(self) -> dict[str, Any]:
        """JSON options (spec, spreads, window) stored in the model file."""
        return {"features": self.spec.to_dict(), "scale": [float(v) for v in self.scale],
                "window": self.window}

    @classmethod
    def from_options(cls, options: Mapping[str, Any], features: Sequence[np.ndarray],
                     labels: Sequence[str], names: Sequence[str] | None = None) -> MotionClassifier:
        """Inverse of :meth:`options` with the stored unstandardised template features."""
        try:
            spec = FeatureSpec(**dict(options["features"]))
            scale = np.asarray(options["scale"], dtype=np.float64)
            window = float(options["window"])
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f"bad recognition options in the model ({e})") from None
        if scale.shape != (len(spec.channels),) or not np.all(scale > 0):
            raise InputError("bad recognition options in the model (channel spreads)")
        return cls.from_features(features, labels, names, spec=spec, window=window, scale=scale)

    def features(self, rec: Recording) -> np.ndarray:
        """Standardised query features (M, C)."""
        return recording_features(rec, self.spec) / self.scale

    def classify(self, rec: Recording) -> Prediction:
        """The label of the nearest template (score ū, lower = closer)."""
        q = self.features(rec)
        win = max(1, round(self.window * q.shape[0])) if self.window < 1.0 else None
        w = self.spec.weights()
        if self.alignment:
            assert isinstance(self.templates, AlignedTemplates)
            m = aligned_nearest(q, self.templates, window=win, weights=w)
            idx, dist, label = m.index, m.distance, m.label
        else:
            assert isinstance(self.templates, TemplateSet)
            r = knn(q, self.templates, 1, window=win, weights=w)
            idx, dist = int(r.indices[0]), float(r.distances[0])
            label = r.labels[0] if r.labels else None
        return Prediction(label=str(label), score=float(dist), method="dtw", neighbour=self.names[idx],
                          scores={str(label): float(dist)})
