"""Rigid (Kabsch) and similarity (Umeyama) alignment of corresponding 3-D points, and the
positional errors left after it.

Given corresponding points a_k, b_k (k = 1..N, in the trajectory's length unit L), :func:`kabsch`
finds the rotation R (proper, det R = +1), translation t and — optionally — scale s minimising
Σ_k ‖a_k − (s R b_k + t)‖². Rows with a NaN in either point (lost samples) are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.signature.errors import InputError, TooShortError

MIN_PAIRS = 3


def _pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or b.shape != a.shape:
        raise InputError(f"alignment needs two (N, 3) point sets of equal shape, got {a.shape} and {b.shape}")
    if np.isinf(a).any() or np.isinf(b).any():
        raise InputError("alignment points contain infinite values")
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    n = int(ok.sum())
    if n < MIN_PAIRS:
        raise TooShortError(f"alignment needs at least {MIN_PAIRS} pairs of valid points, got {n}")
    return a[ok], b[ok]


def kabsch(a: np.ndarray, b: np.ndarray, scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Best rigid (or, with ``scale``, similarity) transform mapping ``b`` onto ``a``.

    Args:
        a, b: (N, 3) corresponding points; rows with NaN in either are skipped.
        scale: also fit a uniform scale s > 0 (Umeyama 1991); otherwise s = 1.

    Returns:
        (R, t, s): R (3, 3) proper rotation, t (3,), s float, with a ≈ s · R b + t, i.e.
        ``a_hat = s * b @ R.T + t``.

    Raises:
        InputError: bad shapes or infinite values; TooShortError: fewer than 3 valid pairs.
    """
    pa, pb = _pairs(a, b)
    ca = pa.mean(axis=0)
    cb = pb.mean(axis=0)
    xa = pa - ca
    xb = pb - cb
    h = xb.T @ xa  # (3, 3) cross-covariance Σ b_k a_kᵀ
    u, sv, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    if d == 0:
        d = 1.0
    dm = np.diag([1.0, 1.0, d])
    r = vt.T @ dm @ u.T
    s = 1.0
    if scale:
        var_b = float((xb * xb).sum())
        if var_b <= 0:
            raise InputError("cannot fit a scale: the points of b all coincide")
        s = float((sv * np.diag(dm)).sum() / var_b)
    t = ca - s * (r @ cb)
    return r, t, s


@dataclass(frozen=True, eq=False)
class AlignmentResult:
    """Errors after aligning b onto a.

    Attributes:
        rms: root-mean-square distance ‖a_k − (s R b_k + t)‖ over the valid pairs (L).
        max: largest such distance (L).
        n_pairs: number of valid pairs used.
        rotation (3, 3), translation (3,), scale: the fitted transform.
        residuals: (N,) distances per input pair, NaN where a pair was skipped.
    """

    rms: float
    max: float
    n_pairs: int
    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    residuals: np.ndarray


def align(a: np.ndarray, b: np.ndarray, scale: bool = False) -> AlignmentResult:
    """Fit :func:`kabsch` and report the residual distances (rows with NaN skipped)."""
    r, t, s = kabsch(a, b, scale=scale)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    res = np.linalg.norm(a - (s * b @ r.T + t), axis=1)
    ok = np.isfinite(res)
    rv = res[ok]
    return AlignmentResult(
        rms=float(np.sqrt(np.mean(rv * rv))), max=float(rv.max()), n_pairs=int(ok.sum()),
        rotation=r, translation=t, scale=s, residuals=res,
    )


def aligned_errors(a: np.ndarray, b: np.ndarray, scale: bool = False) -> tuple[float, float]:
    """(rms, max) distance between corresponding points after aligning ``b`` onto ``a`` (L)."""
    res = align(a, b, scale=scale)
    return res.rms, res.max
