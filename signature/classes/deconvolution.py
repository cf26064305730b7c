"""Gaussian mixtures of rows measured with known, per-row errors ("extreme deconvolution").

A class model's rows y_i come with per-row, per-channel standard errors (the signature's
``*_se`` channels, carried through the row preparation). Under the errors-in-variables model
y_i = z_i + e_i, z_i ~ Σ_k π_k N(μ_k, Σ_k), e_i ~ N(0, S_i) with S_i = diag(s_i²) known, the
density of a row is Σ_k π_k N(y_i; μ_k, Σ_k + S_i): a row with a large error contributes a
broad, nearly flat density, so it neither pulls the fit nor decides a classification —
inverse-variance weighting for a joint (full-covariance) model. The EM of Bovy, Hogg & Roweis
(2011, Ann. Appl. Stat. 5, 1657) fits (π, μ, Σ) under this model; :func:`deconvolve` runs it
from an ordinary mixture fit.
"""

from __future__ import annotations

import math

import numpy as np


def noisy_log_density(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray,
                      x: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """(N,) log Σ_k π_k N(x_i; μ_k, Σ_k + diag(s2_i)): weights (K,), means (K, D), covariances
    (K, D, D), rows x (N, D), error variances s2 (N, D) in the rows' units (0: exact)."""
    comp, _ = _components(weights, means, covariances, x, s2)
    mx = np.max(comp, axis=0)
    return mx + np.log(np.sum(np.exp(comp - mx), axis=0))


def _components(weights, means, covariances, x, s2):
    """(K, N) log π_k N(x_i; μ_k, T_ik) and the Cholesky factors of T_ik = Σ_k + S_i."""
    d_n = means.shape[1]
    t = covariances[:, None, :, :] + s2[None, :, :, None] * np.eye(d_n)  # (K, N, D, D)
    chol = np.linalg.cholesky(t)
    diff = x[None, :, :] - means[:, None, :]  # (K, N, D)
    z = np.linalg.solve(chol, diff[..., None])[..., 0]
    logdet = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=2, axis2=3)), axis=2)
    with np.errstate(divide="ignore"):
        logw = np.log(weights)
    comp = logw[:, None] - 0.5 * (np.sum(z * z, axis=2) + logdet + d_n * math.log(2.0 * math.pi))
    return comp, chol


def deconvolve(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, x: np.ndarray,
               s2: np.ndarray, reg_covar: float, iterations: int = 30
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extreme-deconvolution EM from an initial mixture: (weights, means, covariances) of the
    error-free rows z, with ``reg_covar`` added to every covariance diagonal as in the ordinary
    fit. Shapes as in :func:`noisy_log_density`; a fixed number of iterations (the ordinary fit is
    a close start)."""
    w, mu, cov = (np.array(a, dtype=np.float64) for a in (weights, means, covariances))
    d_n = mu.shape[1]
    eye = np.eye(d_n)
    for _ in range(iterations):
        comp, chol = _components(w, mu, cov, x, s2)
        r = np.exp(comp - np.max(comp, axis=0))
        r /= r.sum(axis=0)  # (K, N) responsibilities
        diff = x[None, :, :] - mu[:, None, :]
        # b = μ + Σ T⁻¹ (x − μ), B = Σ − Σ T⁻¹ Σ (posterior mean and covariance of z_i)
        tinv_diff = np.linalg.solve(np.swapaxes(chol, 2, 3), np.linalg.solve(chol, diff[..., None]))[..., 0]
        b = mu[:, None, :] + np.einsum("kde,kne->knd", cov, tinv_diff)
        tinv_cov = np.linalg.solve(np.swapaxes(chol, 2, 3),
                                   np.linalg.solve(chol, np.broadcast_to(cov[:, None], chol.shape)))
        big_b = cov[:, None] - np.einsum("kde,knef->kndf", cov, tinv_cov)
        nk = r.sum(axis=1)
        w = nk / nk.sum()
        mu = np.einsum("kn,knd->kd", r, b) / nk[:, None]
        dev = b - mu[:, None, :]
        cov = (np.einsum("kn,knd,kne->kde", r, dev, dev) + np.einsum("kn,knde->kde", r, big_b)) \
            / nk[:, None, None] + reg_covar * eye
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    return w, mu, cov
