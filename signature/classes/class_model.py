"""GMM "cluster signatures" of motion classes (Wu & Li 2010, Sections 2.3 and 3.2).

A class model is a Gaussian mixture over the rows ``[time, κ, κ_s, τ, τ_s, speed]`` of several
demonstrations (instances) of one motion, fitted with scikit-learn's ``GaussianMixture`` (full
covariances), the number of components chosen by BIC.

How an instance's signature becomes GMM rows (:func:`prepare_instance`, :meth:`ClassModel.features`):

1. **Rows.** Samples where κ, κ_s or speed are undefined (NaN) are dropped. Where only τ or τ_s
   is undefined (a straight stretch, κ ≈ 0) they are imputed as 0: there the torsion has no
   effect on the curve's shape and the reproduction integrator uses τ = 0 too. The imputed
   fraction is recorded in the model (``imputed_fraction``).
2. **Time** is normalised per instance to τ = (t − t₀)/T ∈ [0, 1], T the described duration.
3. **Speed** is modelled as the arc-length rate per unit normalised time, ds/dτ = v·T (units L),
   so the class reproduction has a length: ∫ (ds/dτ) dτ over [0, 1] is the instance's length ℓ.
4. **Length normalisation** (``normalise="length"``, the default) makes the rows dimensionless
   and scale-invariant: κ·ℓ, κ_s·ℓ², τ·ℓ, τ_s·ℓ², (ds/dτ)/ℓ, with ℓ the instance's arc length
   (∫ v dt). The class reproduction restores the class's mean length ℓ̄ and mean duration T̄.
   ``normalise="none"`` keeps the units 1/L, 1/L² and L.
5. **Resampling** to ``n_points`` uniform values of τ (linear interpolation), so every instance
   weighs the same in the fit whatever its sampling rate or duration.
6. **Optional DTW alignment** (``align=True``): every instance is aligned by DTW (symmetric2,
   over the scaled signature channels, time excluded) to a reference instance — the medoid, the
   instance with the smallest summed DTW distance to the others — and replaced by the mean of its
   samples matched to each reference sample, on the reference's time grid.
7. **Channel scaling** (:class:`ChannelScaling`): each of the five channels is mapped by
   y = asinh(x / x₀) with x₀ the median |x| over all training rows (imputed τ rows excluded;
   floored at 1 % of the curvature scale in matching units, see :meth:`ChannelScaling.fit`).
   asinh is linear near 0 and logarithmic in the tails, which tames the spikes of κ at stops and
   corners and of the derivative channels, so the rows are closer to Gaussian. Time stays in
   [0, 1]. All class models of a :class:`ClassModelSet` share one scaling, so their likelihoods
   are comparable.

The mixture is fitted with ``reg_covar = 1e-3`` added to every covariance diagonal (a floor of
≈ 0.03 on each scaled channel's standard deviation): without it, a class whose signature is nearly
constant (a helix) gets so tight a model that unseen instances of it score below a broad class.

A model's likelihood of a new signature (:meth:`ClassModel.log_likelihood`) is the mean
log-density per row of its prepared rows (aligned to the model's reference first when the model
was fitted with ``align=True``).

Files: :func:`save_models` / :func:`load_models` write one NPZ holding a :class:`ClassModelSet`
(per-label GMMs, the shared scaling, the DTW templates, the describe options) as plain arrays and
JSON strings — no pickles; :data:`MODEL_FORMAT_VERSION` is checked on reading.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from trajsig.signature.atomic import atomic_path
from trajsig.signature.classes.model_check import check_model_npz
from trajsig.signature.errors import FileFormatError, InputError, TooShortError
from trajsig.signature.signature_type import CHANNELS, Signature

SIG_CHANNELS = (*CHANNELS, "speed")
"""The five modelled signature channels, in row order after ``time``."""
FEATURES = ("time", *SIG_CHANNELS)
"""Column names of the GMM rows."""
NORMALISATIONS = ("length", "none")
MODEL_FORMAT = "trajsig-class-models"
MODEL_FORMAT_VERSION = 1
DEFAULT_COMPONENTS = (1, 6)
SCALE_FLOOR = 0.01


def _ro(a: Any) -> np.ndarray:
    arr = np.array(a, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------------------------
# channel scaling
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ChannelScaling:
    """y = asinh(x / x0) per signature channel (κ, κ_s, τ, τ_s, speed); x0 (5,) > 0."""

    x0: np.ndarray

    def __post_init__(self) -> None:
        x0 = _ro(self.x0).reshape(-1)
        if x0.shape != (len(SIG_CHANNELS),) or not np.all(np.isfinite(x0)) or np.any(x0 <= 0):
            raise InputError(f"channel scaling needs {len(SIG_CHANNELS)} finite positive scales")
        object.__setattr__(self, "x0", x0)

    def forward(self, x: np.ndarray) -> np.ndarray:
        """(M, 5) channel values → (M, 5) scaled values."""
        return np.arcsinh(np.asarray(x, dtype=np.float64) / self.x0)

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """(..., 5) scaled values → channel values."""
        return np.sinh(np.asarray(y, dtype=np.float64)) * self.x0

    def log_jacobian(self, x: np.ndarray) -> np.ndarray:
        """(M,) log |det dy/dx| of the map at each row (to compare densities across scalings)."""
        x = np.asarray(x, dtype=np.float64)
        return -np.sum(np.log(self.x0) + 0.5 * np.log1p((x / self.x0) ** 2), axis=-1)

    @classmethod
    def fit(cls, values: np.ndarray, imputed: np.ndarray | None = None,
            floor: float = SCALE_FLOOR) -> ChannelScaling:
        """Scales from training rows (M, 5): x0 = median |x| per channel over finite rows
        (rows flagged ``imputed`` (M,) excluded for τ and τ_s), floored at ``floor`` times the
        dimensionally matching power of the curvature scale (τ: x0_κ; κ_s, τ_s: x0_κ²) so a
        channel that is zero up to rounding (κ_s on a circle) is not blown up to O(1) noise; a
        channel without any scale gets x0 = 1."""
        v = np.abs(np.asarray(values, dtype=np.float64))
        x0 = np.zeros(len(SIG_CHANNELS))
        for c in range(len(SIG_CHANNELS)):
            col = v[:, c]
            if imputed is not None and SIG_CHANNELS[c] in ("tau", "tau_s"):
                col = col[~imputed]
            col = col[np.isfinite(col)]
            x0[c] = float(np.median(col)) if col.size else 0.0
        k0 = x0[0] if x0[0] > 0 else 1.0
        x0[0] = k0
        x0[1] = max(x0[1], floor * k0**2)
        x0[2] = max(x0[2], floor * k0)
        x0[3] = max(x0[3], floor * k0**2)
        if not x0[4] > 0:
            x0[4] = 1.0
        return cls(x0)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "asinh", "x0": [float(v) for v in self.x0]}


# --------------------------------------------------------------------------------------------
# instances → rows
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Instance:
    """One demonstration prepared for the GMM (before channel scaling).

    Attributes:
        time: (n,) normalised time τ ∈ [0, 1].
        values: (n, 5) κ, κ_s, τ, τ_s, ds/dτ (length-normalised or not, see the module doc).
        imputed: (n,) bool, τ and τ_s imputed as 0 at this row (before resampling: nearest).
        duration: T in s; length: ℓ in L (arc length of the described samples).
        start, frame: pose of the first described sample (or None).
    """

    time: np.ndarray
    values: np.ndarray
    imputed: np.ndarray
    duration: float
    length: float
    start: np.ndarray | None
    frame: np.ndarray | None


def prepare_instance(sig: Signature, *, normalise: str = "length", n_points: int | None = None
                     ) -> Instance:
    """Turn a signature into GMM rows (steps 1–5 of the module doc; no scaling, no alignment).

    ``n_points`` resamples to that many uniform τ values (None keeps the described samples).
    Raises :class:`InputError` without a speed channel, :class:`TooShortError` with fewer than
    two described samples or a zero length.
    """
    if normalise not in NORMALISATIONS:
        raise InputError(f"normalise must be one of {', '.join(NORMALISATIONS)}, got {normalise!r}")
    if sig.speed is None:
        raise InputError("the signature has no speed channel (ds/dt); class models need it")
    t = sig.t
    keep = np.isfinite(sig.kappa) & np.isfinite(sig.kappa_s) & np.isfinite(sig.speed)
    if np.count_nonzero(keep) < 2 or t[-1] <= t[0]:
        raise TooShortError(f"signature has {np.count_nonzero(keep)} described samples; "
                            "a class instance needs at least 2")
    duration = float(t[-1] - t[0])
    tk = t[keep]
    speed = np.clip(sig.speed[keep], 0.0, None)
    length = float(np.trapezoid(speed, tk))
    if not length > 0:
        raise TooShortError("signature has zero length (speed is 0 everywhere)")
    tau = sig.tau[keep]
    tau_s = sig.tau_s[keep]
    imputed = ~(np.isfinite(tau) & np.isfinite(tau_s))
    values = np.column_stack([sig.kappa[keep], sig.kappa_s[keep], np.where(imputed, 0.0, tau),
                              np.where(imputed, 0.0, tau_s), speed * duration])
    if normalise == "length":
        values *= np.array([length, length**2, length, length**2, 1.0 / length])
    time = (tk - t[0]) / duration
    if n_points is not None:
        if n_points < 2:
            raise InputError(f"n_points must be at least 2, got {n_points}")
        grid = np.linspace(0.0, 1.0, n_points)
        values = np.column_stack([np.interp(grid, time, values[:, c]) for c in range(values.shape[1])])
        idx = np.clip(np.searchsorted(time, grid), 0, time.size - 1)
        imputed = imputed[idx]
        time = grid
    return Instance(time=time, values=values, imputed=imputed, duration=duration, length=length,
                    start=sig.start, frame=sig.frame)


def align_rows(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """DTW-align scaled rows ``values`` (n, C) to ``reference`` (m, C): returns (m, C), the mean
    of the rows matched to each reference sample (symmetric2, full window)."""
    from trajsig.signature.matching.dtw import dtw

    res = dtw(reference, values, step="symmetric2", return_path=True)
    path = res.path
    assert path is not None
    m, c = reference.shape
    counts = np.bincount(path[:, 0], minlength=m).astype(np.float64)
    out = np.empty((m, c))
    for k in range(c):
        out[:, k] = np.bincount(path[:, 0], weights=values[path[:, 1], k], minlength=m) / counts
    return out


def medoid(sequences: Sequence[np.ndarray]) -> int:
    """Index of the sequence with the smallest summed DTW distance (symmetric2 ū) to the others."""
    from trajsig.signature.matching.dtw import dtw_distance

    n = len(sequences)
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            u = dtw_distance(sequences[i], sequences[j], step="symmetric2")
            d[i, j] = d[j, i] = 2.0 * u / (len(sequences[i]) + len(sequences[j]))
    return int(np.argmin(d.sum(axis=1)))


# --------------------------------------------------------------------------------------------
# mixture densities
# --------------------------------------------------------------------------------------------
def gmm_log_density(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray,
                    x: np.ndarray) -> np.ndarray:
    """log p(x) under a full-covariance mixture: weights (K,), means (K, D), covariances
    (K, D, D), x (N, D) → (N,)."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    d_n = means.shape[1]
    chol = np.linalg.cholesky(covariances)                         # (K, D, D)
    diff = x[None, :, :] - means[:, None, :]                       # (K, N, D)
    z = np.linalg.solve(chol, diff.transpose(0, 2, 1))             # (K, D, N)
    maha = np.sum(z * z, axis=1)                                   # (K, N)
    logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    with np.errstate(divide="ignore"):
        logw = np.log(weights)
    comp = logw[:, None] - 0.5 * (maha + logdet[:, None] + d_n * math.log(2.0 * math.pi))
    mx = np.max(comp, axis=0)
    return mx + np.log(np.sum(np.exp(comp - mx), axis=0))


# --------------------------------------------------------------------------------------------
# the class model
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ClassModel:
    """The GMM cluster signature of one motion class.

    Attributes:
        label: class name.
        weights (K,), means (K, 6), covariances (K, 6, 6): the mixture over the scaled rows
            ``[time, κ, κ_s, τ, τ_s, ds/dτ]`` (:data:`FEATURES`).
        scaling: the channel scaling of the rows.
        normalise: ``"length"`` or ``"none"`` (module doc, step 4).
        n_points: rows per instance (resampling grid).
        aligned: whether instances were DTW-aligned to ``reference`` before fitting.
        reference: (n_points, 5) scaled channel rows of the reference instance (empty if none).
        n_instances: demonstrations fitted.
        duration_mean, duration_std: T̄ and its spread over the instances (s).
        length_mean, length_std: ℓ̄ and its spread (L).
        start, frame: pose (start point, Frenet frame [T N B]) of the reference instance, or None.
        k_values, bic: the component counts tried and their BIC (the chosen K has the minimum).
        imputed_fraction: fraction of training rows with τ, τ_s imputed as 0.
        train_log_likelihood: mean log-density per training row.
    """

    label: str
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    scaling: ChannelScaling
    normalise: str
    n_points: int
    aligned: bool
    reference: np.ndarray
    n_instances: int
    duration_mean: float
    duration_std: float
    length_mean: float
    length_std: float
    start: np.ndarray | None = None
    frame: np.ndarray | None = None
    k_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bic: np.ndarray = field(default_factory=lambda: np.zeros(0))
    imputed_fraction: float = 0.0
    train_log_likelihood: float = float("nan")

    def __post_init__(self) -> None:
        w, mu, cov = _ro(self.weights).reshape(-1), _ro(self.means), _ro(self.covariances)
        k, d = w.shape[0], len(FEATURES)
        if mu.shape != (k, d) or cov.shape != (k, d, d):
            raise InputError(f"class model {self.label!r}: mixture arrays have inconsistent shapes "
                             f"(weights {w.shape}, means {mu.shape}, covariances {cov.shape})")
        if not (np.all(np.isfinite(w)) and np.all(w >= 0) and abs(w.sum() - 1.0) < 1e-6):
            raise InputError(f"class model {self.label!r}: weights must be non-negative and sum to 1")
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise InputError(f"class model {self.label!r}: a covariance is not positive definite") from None
        if self.normalise not in NORMALISATIONS:
            raise InputError(f"class model {self.label!r}: unknown normalisation {self.normalise!r}")
        ref = _ro(self.reference)
        if ref.size == 0:
            ref = _ro(np.zeros((0, len(SIG_CHANNELS))))
        if self.aligned and ref.shape != (self.n_points, len(SIG_CHANNELS)):
            raise InputError(f"class model {self.label!r}: aligned model needs a reference "
                             f"of shape ({self.n_points}, {len(SIG_CHANNELS)})")
        for name, arr in (("weights", w), ("means", mu), ("covariances", cov), ("reference", ref)):
            object.__setattr__(self, name, arr)
        for name in ("k_values", "bic"):
            object.__setattr__(self, name, _ro(getattr(self, name)).reshape(-1))
        if self.start is not None:
            object.__setattr__(self, "start", _ro(self.start).reshape(3))
        if self.frame is not None:
            object.__setattr__(self, "frame", _ro(self.frame).reshape(3, 3))
        object.__setattr__(self, "n_points", int(self.n_points))
        object.__setattr__(self, "n_instances", int(self.n_instances))

    @property
    def n_components(self) -> int:
        return int(self.weights.shape[0])

    def features(self, sig: Signature) -> np.ndarray:
        """(n_points, 6) scaled rows of ``sig`` as this model sees them (aligned if the model is)."""
        inst = prepare_instance(sig, normalise=self.normalise, n_points=self.n_points)
        y = self.scaling.forward(inst.values)
        if self.aligned:
            y = align_rows(y, self.reference)
        return np.column_stack([np.linspace(0.0, 1.0, y.shape[0]), y])

    def log_density(self, rows: np.ndarray) -> np.ndarray:
        """(N,) log-density of scaled rows (N, 6)."""
        return gmm_log_density(self.weights, self.means, self.covariances, rows)

    def log_likelihood(self, sig: Signature) -> float:
        """Mean log-density per row of ``sig``'s prepared rows (higher = more typical)."""
        return float(np.mean(self.log_density(self.features(sig))))


def _component_range(components: tuple[int, int] | int) -> tuple[int, int]:
    if isinstance(components, int):
        components = (components, components)
    k_min, k_max = int(components[0]), int(components[1])
    if k_min < 1 or k_max < k_min:
        raise InputError(f"component range must satisfy 1 <= min <= max, got {k_min}..{k_max}")
    return k_min, k_max


def _prepare_instances(signatures: Sequence[Signature], normalise: str, n_points: int | None,
                       who: Sequence[str]) -> tuple[list, int]:
    """Every instance resampled for fitting (``prepare_instance``); ``n_points`` defaults to the
    median number of described samples (at least 10). Errors name the instance (``who``)."""
    if n_points is None:
        n_points = max(10, int(np.median([np.count_nonzero(np.isfinite(s.kappa)) for s in signatures])))
    insts = []
    for s, name in zip(signatures, who, strict=True):
        try:
            insts.append(prepare_instance(s, normalise=normalise, n_points=n_points))
        except InputError as e:
            raise InputError(f"{name}: {e}") from None
    return insts, n_points


def _fit_scaling(insts: Sequence) -> ChannelScaling:
    """The channel scaling fitted over the prepared instances' rows."""
    return ChannelScaling.fit(np.vstack([x.values for x in insts]),
                              np.concatenate([x.imputed for x in insts]))


def fit_class_model(signatures: Sequence[Signature], label: str = "class", *,
                    components: tuple[int, int] | int = DEFAULT_COMPONENTS,
                    normalise: str = "length", align: bool = False, n_points: int | None = None,
                    scaling: ChannelScaling | None = None, reg_covar: float = 1e-3, n_init: int = 2,
                    random_state: int = 0) -> ClassModel:
    """Fit the GMM cluster signature of one class from its instances' signatures.

    Args:
        signatures: the instances (each with a speed channel).
        components: (min, max) number of mixture components searched by BIC; the upper end is
            capped at the number of instances (a class has no more components than demonstrations).
        normalise: ``"length"`` (default, scale-invariant) or ``"none"``.
        align: DTW-align the instances to their medoid first.
        n_points: resampling grid (default: the median number of described samples, at least 10).
        scaling: a shared channel scaling (default: fitted on these instances).
        reg_covar, n_init, random_state: passed to ``sklearn.mixture.GaussianMixture``.

    Raises:
        InputError: fewer instances than the minimum number of components, bad options.
    """
    from sklearn.mixture import GaussianMixture
    from threadpoolctl import threadpool_limits

    k_min, k_max = _component_range(components)
    n_inst = len(signatures)
    if n_inst < k_min:
        raise InputError(f"class {label!r} has {n_inst} instance(s), fewer than the {k_min} "
                         f"mixture component(s) asked for")
    insts, n_points = _prepare_instances(signatures, normalise, n_points,
                                         [f"class {label!r}, instance {i}" for i in range(n_inst)])
    if scaling is None:
        scaling = _fit_scaling(insts)
    scaled = [scaling.forward(x.values) for x in insts]
    ref_idx = 0
    reference = np.zeros((0, len(SIG_CHANNELS)))
    if align and n_inst > 1:
        ref_idx = medoid(scaled)
        reference = scaled[ref_idx]
        scaled = [align_rows(y, reference) for y in scaled]
    elif align:
        reference = scaled[0]
    grid = np.linspace(0.0, 1.0, n_points)
    x = np.vstack([np.column_stack([grid, y]) for y in scaled])
    k_hi = min(k_max, n_inst)
    best, bics, ks = None, [], []
    for k in range(k_min, k_hi + 1):
        gm = GaussianMixture(n_components=k, covariance_type="full", reg_covar=reg_covar,
                             n_init=n_init, random_state=random_state, max_iter=500)
        # small problems: multi-threaded BLAS/OpenMP (k-means init) only add contention (measured
        # 0.3 s → 20 s per class on a loaded 2-core machine)
        with threadpool_limits(limits=1):
            gm.fit(x)
        b = float(gm.bic(x))
        ks.append(k)
        bics.append(b)
        if best is None or b < min(bics[:-1]):
            best = gm
    assert best is not None
    durations = np.array([i.duration for i in insts])
    lengths = np.array([i.length for i in insts])
    ref = insts[ref_idx]
    return ClassModel(
        label=str(label), weights=best.weights_, means=best.means_, covariances=best.covariances_,
        scaling=scaling, normalise=normalise, n_points=n_points, aligned=bool(align),
        reference=reference, n_instances=n_inst, duration_mean=float(durations.mean()),
        duration_std=float(durations.std()), length_mean=float(lengths.mean()),
        length_std=float(lengths.std()), start=ref.start, frame=ref.frame,
        k_values=np.array(ks, dtype=np.float64), bic=np.array(bics),
        imputed_fraction=float(np.mean(np.concatenate([i.imputed for i in insts]))),
        train_log_likelihood=float(np.mean(gmm_log_density(best.weights_, best.means_,
                                                           best.covariances_, x))),
    )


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
    """

    models: Mapping[str, ClassModel]
    scaling: ChannelScaling
    templates: tuple[Template, ...] = ()
    describe_options: Mapping[str, Any] = field(default_factory=dict)
    dtw_options: Mapping[str, Any] = field(default_factory=dict)
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.models:
            raise InputError("a class-model set needs at least one class")
        object.__setattr__(self, "models", MappingProxyType(dict(self.models)))
        object.__setattr__(self, "templates", tuple(self.templates))
        for name in ("describe_options", "dtw_options", "metadata"):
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


def fit_class_models(signatures: Sequence[Signature], labels: Sequence[str], *,
                     names: Sequence[str] | None = None, keep_templates: bool = True,
                     describe_options: Mapping[str, Any] | None = None,
                     dtw_options: Mapping[str, Any] | None = None,
                     metadata: Mapping[str, Any] | None = None, **fit_options: Any) -> ClassModelSet:
    """Fit one :class:`ClassModel` per label with a shared channel scaling.

    ``fit_options`` go to :func:`fit_class_model` (``components``, ``normalise``, ``align``,
    ``n_points``, ...); ``n_points`` defaults to the median described length over all instances.
    """
    if len(signatures) != len(labels):
        raise InputError(f"{len(signatures)} signatures but {len(labels)} labels")
    if names is not None and len(names) != len(signatures):
        raise InputError(f"{len(signatures)} signatures but {len(names)} names")
    if not signatures:
        raise InputError("no training signatures")
    normalise = fit_options.get("normalise", "length")
    n_points = fit_options.pop("n_points", None)
    insts, n_points = _prepare_instances(
        signatures, normalise, n_points,
        list(names) if names is not None else [f"instance {i}" for i in range(len(signatures))])
    scaling = _fit_scaling(insts)
    order: dict[str, list[int]] = {}
    for i, lab in enumerate(labels):
        order.setdefault(str(lab), []).append(i)
    models = {lab: fit_class_model([signatures[i] for i in idx], lab, scaling=scaling,
                                   n_points=n_points, **fit_options)
              for lab, idx in order.items()}
    templates: tuple[Template, ...] = ()
    if keep_templates:
        templates = tuple(Template(str(lab), names[i] if names is not None else str(i), signatures[i])
                          for i, lab in enumerate(labels))
    return ClassModelSet(models=models, scaling=scaling, templates=templates,
                         describe_options=describe_options or {}, dtw_options=dtw_options or {},
                         metadata=metadata or {})


# --------------------------------------------------------------------------------------------
# NPZ files (no pickles)
# --------------------------------------------------------------------------------------------
_MODEL_SCALARS = ("normalise", "n_points", "aligned", "n_instances", "duration_mean", "duration_std",
                  "length_mean", "length_std", "imputed_fraction", "train_log_likelihood")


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
            scaling = ChannelScaling(z["scaling_x0"])
            models: dict[str, ClassModel] = {}
            for i, lab in enumerate(z["labels"]):
                pre = f"m{i}_"
                sc = json.loads(str(z[pre + "json"]))
                label = sc.pop("label", str(lab))
                sc = {k: (float("nan") if v is None else v) for k, v in sc.items()}
                models[label] = ClassModel(
                    label=label, weights=z[pre + "weights"], means=z[pre + "means"],
                    covariances=z[pre + "covariances"],
                    scaling=ChannelScaling(z[pre + "scaling_x0"]) if pre + "scaling_x0" in files else scaling,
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
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such model file") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError, zipfile.BadZipFile,
            EOFError) as e:
        raise FileFormatError(f"{p}: not a readable class-model file ({type(e).__name__})") from None
    return ClassModelSet(models=models, scaling=scaling, templates=tuple(templates),
                         describe_options=meta.get("describe_options", {}),
                         dtw_options=meta.get("dtw_options", {}), metadata=meta.get("metadata", {}))
