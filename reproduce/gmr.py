"""Gaussian mixture regression (GMR) and reproduction from a motion class (Wu & Li 2010, §3.2).

Given a joint mixture p(x, y) = Σ_k π_k N([x; y] | μ_k, Σ_k), GMR gives the conditional
p(y | x) = Σ_k h_k(x) N(y | μ_k^{y|x}, Σ_k^{y|x}) with

    h_k(x) ∝ π_k N(x | μ_k^x, Σ_k^xx)                       (responsibilities, Σ_k h_k = 1)
    μ_k^{y|x} = μ_k^y + Σ_k^yx (Σ_k^xx)⁻¹ (x − μ_k^x)
    Σ_k^{y|x} = Σ_k^yy − Σ_k^yx (Σ_k^xx)⁻¹ Σ_k^xy

and its moments (law of total covariance)

    E[y | x]   = Σ_k h_k μ_k^{y|x}
    Cov[y | x] = Σ_k h_k (Σ_k^{y|x} + μ_k^{y|x} μ_k^{y|x}ᵀ) − E[y|x] E[y|x]ᵀ.

For a class model (``signature.classes.class_model``) x is the normalised time τ and y the five scaled
signature channels; :func:`class_signature` maps the conditional mean back to a
:class:`~signature.Signature` (t = τ·T̄, channel scaling inverted, the class's mean length ℓ̄
restored) and :func:`reproduce_class` integrates it with the Section-3.1/4 reproduction
(any variant keyword of ``reproduce.reproduce.reproduce`` passes through).

Sampling (:func:`sample_gmr`): a plausible variant is y(τ) = E[y|τ] + L(τ) z(τ) with
L(τ)L(τ)ᵀ = Cov[y|τ] and z a zero-mean, unit-variance Gaussian process in τ with squared-
exponential correlation exp(−Δτ²/(2ℓ_c²)) per channel, independent across channels. Each
sample's marginal at every τ is then exactly N(E[y|τ], Cov[y|τ]) — the Gaussian with the GMR's
moments, not the full (multi-modal) conditional mixture — and ℓ_c sets how smoothly the variant
departs from the mean (ℓ_c → ∞: one constant offset in units of the local standard deviation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from trajsig.signature.classes.class_model import FEATURES, ClassModel
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

if TYPE_CHECKING:
    from trajsig.reproduce.variant import Variant


@dataclass(frozen=True, eq=False)
class GMRPrediction:
    """Conditional moments of y given x at M inputs.

    Attributes:
        x: (M, I) inputs.
        mean: (M, O) E[y | x].
        covariance: (M, O, O) Cov[y | x].
        responsibilities: (M, K) h_k(x).
        component_means: (M, K, O) μ_k^{y|x}.
        component_covariances: (K, O, O) Σ_k^{y|x} (independent of x).
    """

    x: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    responsibilities: np.ndarray
    component_means: np.ndarray
    component_covariances: np.ndarray


def gmr(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, x: np.ndarray,
        in_dims: Sequence[int] = (0,), out_dims: Sequence[int] | None = None) -> GMRPrediction:
    """Conditional mean and covariance of the ``out_dims`` given the ``in_dims`` (vectorised).

    Args:
        weights: (K,) mixture weights; means: (K, D); covariances: (K, D, D) full.
        x: (M,) or (M, I) input values.
        in_dims: the I input dimensions; out_dims: output dimensions (default: all others).
    """
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    mu = np.asarray(means, dtype=np.float64)
    cov = np.asarray(covariances, dtype=np.float64)
    k_n, d_n = mu.shape
    if w.shape != (k_n,) or cov.shape != (k_n, d_n, d_n):
        raise InputError(f"GMR: inconsistent mixture shapes {w.shape}, {mu.shape}, {cov.shape}")
    i_idx = np.asarray(in_dims, dtype=int).reshape(-1)
    o_idx = (np.setdiff1d(np.arange(d_n), i_idx) if out_dims is None
             else np.asarray(out_dims, dtype=int).reshape(-1))
    if i_idx.size == 0 or o_idx.size == 0 or np.intersect1d(i_idx, o_idx).size:
        raise InputError("GMR: input and output dimensions must be non-empty and disjoint")
    xx = np.asarray(x, dtype=np.float64)
    xx = xx.reshape(-1, 1) if xx.ndim == 1 else xx
    if xx.shape[1] != i_idx.size:
        raise InputError(f"GMR: x has {xx.shape[1]} columns for {i_idx.size} input dimensions")
    s_xx = cov[:, i_idx][:, :, i_idx]                                  # (K, I, I)
    s_yx = cov[:, o_idx][:, :, i_idx]                                  # (K, O, I)
    s_yy = cov[:, o_idx][:, :, o_idx]                                  # (K, O, O)
    chol = np.linalg.cholesky(s_xx)                                    # (K, I, I)
    diff = xx[None, :, :] - mu[:, None, i_idx]                         # (K, M, I)
    # regression coefficients A_k = Σ_yx Σ_xx⁻¹  (K, O, I)
    a = np.linalg.solve(s_xx, s_yx.transpose(0, 2, 1)).transpose(0, 2, 1)
    comp_means = mu[:, None, o_idx] + np.einsum("koi,kmi->kmo", a, diff)   # (K, M, O)
    comp_cov = s_yy - np.einsum("koi,kpi->kop", a, s_yx)                # (K, O, O)
    z = np.linalg.solve(chol, diff.transpose(0, 2, 1))                 # (K, I, M)
    maha = np.sum(z * z, axis=1)                                       # (K, M)
    logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    with np.errstate(divide="ignore"):
        logp = (np.log(w)[:, None] - 0.5 * (maha + logdet[:, None] + i_idx.size * math.log(2 * math.pi)))
    logp -= np.max(logp, axis=0, keepdims=True)
    h = np.exp(logp)
    h /= h.sum(axis=0, keepdims=True)                                  # (K, M)
    mean = np.einsum("km,kmo->mo", h, comp_means)
    second = (np.einsum("km,kop->mop", h, comp_cov)
              + np.einsum("km,kmo,kmp->mop", h, comp_means, comp_means))
    covariance = second - mean[:, :, None] * mean[:, None, :]
    covariance = 0.5 * (covariance + covariance.transpose(0, 2, 1))
    return GMRPrediction(x=xx, mean=mean, covariance=covariance, responsibilities=h.T,
                         component_means=comp_means.transpose(1, 0, 2), component_covariances=comp_cov)


def _psd_sqrt(c: np.ndarray) -> np.ndarray:
    """(M, O, O) symmetric PSD → (M, O, O) lower-triangular L with L Lᵀ = C.

    Cholesky (with a 1e-12 relative jitter) is continuous in C, so L(τ) z varies smoothly with
    τ; an eigen-decomposition would flip eigenvector signs between neighbouring τ."""
    o = c.shape[-1]
    jitter = 1e-12 * np.maximum(np.trace(c, axis1=1, axis2=2) / o, 1e-300)
    return np.linalg.cholesky(c + jitter[:, None, None] * np.eye(o))


def sample_gmr(pred: GMRPrediction, n: int, *, correlation: float = 0.1,
               rng: np.random.Generator | int | None = None) -> np.ndarray:
    """Draw ``n`` temporally coherent variants y(x) from the GMR moments (module doc).

    ``correlation`` is the correlation length ℓ_c in units of the (first) input; ``inf`` gives
    one constant standard-normal offset per variant. Returns (n, M, O).
    """
    if n < 1:
        raise InputError(f"number of samples must be at least 1, got {n}")
    if not correlation > 0:
        raise InputError(f"correlation length must be positive, got {correlation}")
    gen = np.random.default_rng(rng)
    m_n, o_n = pred.mean.shape
    if math.isinf(correlation):
        z = np.repeat(gen.standard_normal((n, 1, o_n)), m_n, axis=1)
    else:
        xs = pred.x[:, 0]
        r = np.exp(-0.5 * ((xs[:, None] - xs[None, :]) / correlation) ** 2)
        vals, vecs = np.linalg.eigh(r)
        root = vecs * np.sqrt(np.clip(vals, 0.0, None))[None, :]       # root rootᵀ = R
        z = np.einsum("ij,njo->nio", root, gen.standard_normal((n, m_n, o_n)))
    l_mat = _psd_sqrt(pred.covariance)                                # (M, O, O)
    return pred.mean[None] + np.einsum("mop,nmp->nmo", l_mat, z)


# --------------------------------------------------------------------------------------------
# class models
# --------------------------------------------------------------------------------------------
def predict_class(model: ClassModel, n_points: int | None = None) -> GMRPrediction:
    """GMR of the scaled signature channels given normalised time on a uniform grid of
    ``n_points`` (default: the model's)."""
    n = model.n_points if n_points is None else int(n_points)
    if n < 2:
        raise InputError(f"n_points must be at least 2, got {n}")
    return gmr(model.weights, model.means, model.covariances, np.linspace(0.0, 1.0, n),
               in_dims=(0,), out_dims=tuple(range(1, len(FEATURES))))


def _unscale(model: ClassModel, y: np.ndarray, duration: float, length: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Scaled rows (M, 5) → channel values (M, 5) as [κ, κ_s, τ, τ_s, ds/dτ] in L units."""
    v = model.scaling.inverse(y)
    if model.normalise == "length":
        v = v / np.array([length, length**2, length, length**2, 1.0 / length])
    return v


def class_signature(model: ClassModel, *, n_points: int | None = None, duration: float | None = None,
                    target_length: float | None = None, scaled_rows: np.ndarray | None = None,
                    speed_scale: float | None = None) -> Signature:
    """The GMR signature instance of a class: the conditional mean (or ``scaled_rows`` (M, 5),
    e.g. a sample) mapped back to a :class:`Signature`.

    t = τ·T (T = ``duration``, default the class's mean duration T̄, s); κ, κ_s, τ, τ_s in 1/L,
    1/L²; speed v = (ds/dτ)/T in L/s. For length-normalised models the speed profile of the
    conditional mean is rescaled so that ∫ v dt equals ``target_length`` (default ℓ̄) exactly (the
    asinh back-transform of a mean is not the mean); ``speed_scale`` overrides that factor (the
    samples of :func:`reproduce_class` reuse the mean's). The start point and initial frame are
    the model's (its reference instance's), when known.
    """
    n = model.n_points if n_points is None else int(n_points)
    dur = model.duration_mean if duration is None else float(duration)
    ell = model.length_mean if target_length is None else float(target_length)
    if not (dur > 0 and ell > 0):
        raise InputError("class reproduction needs a positive duration and length")
    if scaled_rows is None:
        scaled_rows = predict_class(model, n).mean
    rows = np.asarray(scaled_rows, dtype=np.float64)
    n = rows.shape[0]
    tn = np.linspace(0.0, 1.0, n)
    v = _unscale(model, rows, dur, ell)
    ds_dtau = np.clip(v[:, 4], 0.0, None)
    if speed_scale is None:
        total = float(np.trapezoid(ds_dtau, tn))
        speed_scale = ell / total if (model.normalise == "length" and total > 0) else 1.0
    speed = ds_dtau * speed_scale / dur
    return Signature(t=tn * dur, kappa=v[:, 0], kappa_s=v[:, 1], tau=v[:, 2], tau_s=v[:, 3],
                     speed=speed, start=model.start, frame=model.frame, estimator="gmr",
                     params={"label": model.label, "n_components": model.n_components,
                             "speed_scale": float(speed_scale)},
                     )


@dataclass(frozen=True, eq=False)
class ClassReproduction:
    """A class reproduction: the GMR signature and its trajectory, plus sampled variants."""

    signature: Signature
    trajectory: Trajectory
    prediction: GMRPrediction
    sample_signatures: tuple[Signature, ...] = ()
    sample_trajectories: tuple[Trajectory, ...] = ()


def reproduce_class(model: ClassModel, *, n_points: int | None = None, duration: float | None = None,
                    target_length: float | None = None, samples: int = 0, correlation: float = 0.1,
                    rng: np.random.Generator | int | None = None,
                    variant: Variant | None = None) -> ClassReproduction:
    """Reproduce a trajectory from a class model: GMR signature → Section-3.1 integrator.

    ``variant`` (:class:`reproduce.variant.Variant`, default faithful) is the Section-4 setting
    passed to :func:`reproduce.reproduce.reproduce`. ``samples`` > 0 also draws that many variants
    from the conditional covariance (:func:`sample_gmr`) and reproduces each the same way.
    """
    from trajsig.reproduce.reproduce import reproduce

    pred = predict_class(model, n_points)
    sig = class_signature(model, duration=duration, target_length=target_length, scaled_rows=pred.mean)
    traj = reproduce(sig, variant)
    s_sigs: list[Signature] = []
    s_trajs: list[Trajectory] = []
    if samples:
        scale = float(sig.params["speed_scale"])
        for y in sample_gmr(pred, samples, correlation=correlation, rng=rng):
            s = class_signature(model, duration=duration, target_length=target_length, scaled_rows=y,
                                speed_scale=scale)
            s_sigs.append(s)
            s_trajs.append(reproduce(s, variant))
    return ClassReproduction(signature=sig, trajectory=traj, prediction=pred,
                             sample_signatures=tuple(s_sigs), sample_trajectories=tuple(s_trajs))
