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
7. **Channel scaling** (:class:`AsinhScaling`): each of the five channels is mapped by
   y = asinh(x / x₀) with x₀ the median |x| over all training rows (imputed τ rows excluded;
   floored at 1 % of the curvature scale in matching units, see :meth:`AsinhScaling.fit`).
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

**Standard errors** (``se_weighting=True``, an option; off by default): each row carries the
variances of its five channels, from the signature's ``*_se`` channels through the same steps
(scaled by the length normalisation, resampled, DTW-averaged when aligned, and through the asinh
derivative: var y = var x / (x² + x₀²)). The mixture is then refitted by extreme deconvolution
from the ordinary fit, and rows are scored by Σ_k π_k N(y; μ_k, Σ_k + S_row)
(:mod:`signature.classes.deconvolution`): an uncertain row (τ where the hand starts and stops)
neither pulls the class model nor decides a classification. Signatures without standard errors
have zero row variances (the ordinary model).

Files: :func:`save_models` / :func:`load_models` write one NPZ holding a :class:`ClassModelSet`
(per-label GMMs, the shared scaling, the DTW templates, the describe options) as plain arrays and
JSON strings — no pickles; :data:`MODEL_FORMAT_VERSION` is checked on reading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from trajsig.signature.classes.asinh_scaling import SIG_CHANNELS, AsinhScaling, read_only
from trajsig.signature.classes.deconvolution import deconvolve, noisy_log_density
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.signature_type import SE_CHANNELS, Signature

FEATURES = ("time", *SIG_CHANNELS)
"""Column names of the GMM rows."""
NORMALISATIONS = ("length", "none")
MODEL_FORMAT = "trajsig-class-models"
MODEL_FORMAT_VERSION = 1
DEFAULT_COMPONENTS = (1, 6)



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
        variances: (n, 5) error variances of ``values`` (from the signature's standard errors;
            0 where unknown or imputed), in the squared units of ``values``.
        duration: T in s; length: ℓ in L (arc length of the described samples).
        start, frame: pose of the first described sample (or None).
    """

    time: np.ndarray
    values: np.ndarray
    imputed: np.ndarray
    variances: np.ndarray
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
    variances = _row_variances(sig, keep, imputed) * np.array([1.0, 1.0, 1.0, 1.0, duration**2])
    if normalise == "length":
        factors = np.array([length, length**2, length, length**2, 1.0 / length])
        values *= factors
        variances *= factors**2
    time = (tk - t[0]) / duration
    if n_points is not None:
        if n_points < 2:
            raise InputError(f"n_points must be at least 2, got {n_points}")
        grid = np.linspace(0.0, 1.0, n_points)
        values, variances = (np.column_stack([np.interp(grid, time, a[:, c]) for c in range(a.shape[1])])
                             for a in (values, variances))
        idx = np.clip(np.searchsorted(time, grid), 0, time.size - 1)
        imputed = imputed[idx]
        time = grid
    return Instance(time=time, values=values, imputed=imputed, variances=variances,
                    duration=duration, length=length, start=sig.start, frame=sig.frame)


def _row_variances(sig: Signature, keep: np.ndarray, imputed: np.ndarray) -> np.ndarray:
    """(n, 5) squared standard errors of κ, κ_s, τ, τ_s, speed at the kept samples; 0 where a
    standard error is unknown (older files, NaN) and for imputed τ, τ_s."""
    se = [getattr(sig, name) for name in SE_CHANNELS]
    out = np.column_stack([np.zeros(int(keep.sum())) if s is None else np.asarray(s, np.float64)[keep]
                           for s in se]) ** 2
    out[imputed, 2:4] = 0.0
    return np.where(np.isfinite(out), out, 0.0)


def align_rows(values: np.ndarray, reference: np.ndarray,
               variances: np.ndarray | None = None) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """DTW-align scaled rows ``values`` (n, C) to ``reference`` (m, C): returns (m, C), the mean
    of the rows matched to each reference sample (symmetric2, full window). With ``variances``
    (n, C) of the rows, also their variances after averaging, mean variance / count, (m, C)."""
    from trajsig.signature.matching.dtw import dtw

    res = dtw(reference, values, step="symmetric2", return_path=True)
    path = res.path
    assert path is not None
    m, c = reference.shape
    counts = np.bincount(path[:, 0], minlength=m).astype(np.float64)

    def path_mean(a: np.ndarray) -> np.ndarray:
        return np.column_stack([np.bincount(path[:, 0], weights=a[path[:, 1], k], minlength=m)
                                for k in range(c)]) / counts[:, None]

    if variances is None:
        return path_mean(values)
    return path_mean(values), path_mean(variances) / counts[:, None]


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
        se_weighting: fitted and scored with the rows' standard errors (module doc).
    """

    label: str
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    scaling: AsinhScaling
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
    se_weighting: bool = False

    def __post_init__(self) -> None:
        w, mu, cov = read_only(self.weights).reshape(-1), read_only(self.means), read_only(self.covariances)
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
        ref = read_only(self.reference)
        if ref.size == 0:
            ref = read_only(np.zeros((0, len(SIG_CHANNELS))))
        if self.aligned and ref.shape != (self.n_points, len(SIG_CHANNELS)):
            raise InputError(f"class model {self.label!r}: aligned model needs a reference "
                             f"of shape ({self.n_points}, {len(SIG_CHANNELS)})")
        for name, arr in (("weights", w), ("means", mu), ("covariances", cov), ("reference", ref)):
            object.__setattr__(self, name, arr)
        for name in ("k_values", "bic"):
            object.__setattr__(self, name, read_only(getattr(self, name)).reshape(-1))
        if self.start is not None:
            object.__setattr__(self, "start", read_only(self.start).reshape(3))
        if self.frame is not None:
            object.__setattr__(self, "frame", read_only(self.frame).reshape(3, 3))
        object.__setattr__(self, "n_points", int(self.n_points))
        object.__setattr__(self, "n_instances", int(self.n_instances))
        object.__setattr__(self, "se_weighting", bool(self.se_weighting))

    @property
    def n_components(self) -> int:
        return int(self.weights.shape[0])

    def features(self, sig: Signature) -> np.ndarray:
        """(n_points, 6) scaled rows of ``sig`` as this model sees them (aligned if the model is)."""
        return self.rows(sig)[0]

    def rows(self, sig: Signature) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`features` of ``sig`` and their error variances (n_points, 6) (time: 0)."""
        inst = prepare_instance(sig, normalise=self.normalise, n_points=self.n_points)
        y, s2 = scaled_rows(inst, self.scaling)
        if self.aligned:
            y, s2 = align_rows(y, self.reference, s2)
        return _with_time(y), _with_time(s2, 0.0)

    def log_density(self, rows: np.ndarray, variances: np.ndarray | None = None) -> np.ndarray:
        """(N,) log-density of scaled rows (N, 6); with ``se_weighting`` and the rows'
        ``variances`` (N, 6), of the rows measured with those errors."""
        if self.se_weighting and variances is not None:
            return noisy_log_density(self.weights, self.means, self.covariances, rows, variances)
        return gmm_log_density(self.weights, self.means, self.covariances, rows)

    def log_likelihood(self, sig: Signature) -> float:
        """Mean log-density per row of ``sig``'s prepared rows (higher = more typical)."""
        return float(np.mean(self.log_density(*self.rows(sig))))


def scaled_rows(inst: Instance, scaling: AsinhScaling) -> tuple[np.ndarray, np.ndarray]:
    """(n, 5) asinh-scaled channel rows of an instance and their error variances, var x / (x² + x₀²)."""
    return scaling.forward(inst.values), inst.variances / (inst.values**2 + scaling.x0**2)


def _with_time(y: np.ndarray, time: float | None = None) -> np.ndarray:
    """Rows (n, 5) with the normalised-time column in front (uniform grid, or the constant ``time``)."""
    col = np.linspace(0.0, 1.0, y.shape[0]) if time is None else np.full(y.shape[0], time)
    return np.column_stack([col, y])


def _component_range(components: tuple[int, int] | int) -> tuple[int, int]:
    if isinstance(components, int):
        components = (components, components)
    k_min, k_max = int(components[0]), int(components[1])
    if k_min < 1 or k_max < k_min:
        raise InputError(f"component range must satisfy 1 <= min <= max, got {k_min}..{k_max}")
    return k_min, k_max


def prepare_instances(signatures: Sequence[Signature], normalise: str, n_points: int | None,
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


def fit_scaling(insts: Sequence) -> AsinhScaling:
    """The channel scaling fitted over the prepared instances' rows."""
    return AsinhScaling.fit(np.vstack([x.values for x in insts]),
                              np.concatenate([x.imputed for x in insts]))


def fit_class_model(signatures: Sequence[Signature], label: str = "class", *,
                    components: tuple[int, int] | int = DEFAULT_COMPONENTS,
                    normalise: str = "length", align: bool = False, n_points: int | None = None,
                    scaling: AsinhScaling | None = None, reg_covar: float = 1e-3, n_init: int = 2,
                    random_state: int = 0, se_weighting: bool = False) -> ClassModel:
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
        se_weighting: refit the chosen mixture by extreme deconvolution with the rows' standard
            errors and score with them (module doc); the number of components is chosen by BIC
            on the ordinary fits.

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
    insts, n_points = prepare_instances(signatures, normalise, n_points,
                                         [f"class {label!r}, instance {i}" for i in range(n_inst)])
    if scaling is None:
        scaling = fit_scaling(insts)
    scaled, s2 = zip(*(scaled_rows(x, scaling) for x in insts), strict=True)
    ref_idx = 0
    reference = np.zeros((0, len(SIG_CHANNELS)))
    if align and n_inst > 1:
        ref_idx = medoid(scaled)
        reference = scaled[ref_idx]
        scaled, s2 = zip(*(align_rows(y, reference, v) for y, v in zip(scaled, s2, strict=True)),
                         strict=True)
    elif align:
        reference = scaled[0]
    x = np.vstack([_with_time(y) for y in scaled])
    x_s2 = np.vstack([_with_time(v, 0.0) for v in s2])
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
    weights, means, covs = best.weights_, best.means_, best.covariances_
    if se_weighting:
        weights, means, covs = deconvolve(weights, means, covs, x, x_s2, reg_covar)
        train_ll = float(np.mean(noisy_log_density(weights, means, covs, x, x_s2)))
    else:
        train_ll = float(np.mean(gmm_log_density(weights, means, covs, x)))
    durations = np.array([i.duration for i in insts])
    lengths = np.array([i.length for i in insts])
    ref = insts[ref_idx]
    return ClassModel(
        label=str(label), weights=weights, means=means, covariances=covs,
        scaling=scaling, normalise=normalise, n_points=n_points, aligned=bool(align),
        reference=reference, n_instances=n_inst, duration_mean=float(durations.mean()),
        duration_std=float(durations.std()), length_mean=float(lengths.mean()),
        length_std=float(lengths.std()), start=ref.start, frame=ref.frame,
        k_values=np.array(ks, dtype=np.float64), bic=np.array(bics),
        imputed_fraction=float(np.mean(np.concatenate([i.imputed for i in insts]))),
        train_log_likelihood=train_ll, se_weighting=bool(se_weighting),
    )
