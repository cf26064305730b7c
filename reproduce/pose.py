"""A faithful start pose: the rigid pose whose reproduction retraces the described positions.

The estimators store as a signature's pose (``start``, ``frame`` [T N B]) the position and Frenet
frame at the first sample. Under noise that frame comes from the end of a fit window and can be
far off (N, B flipped by ~170° on the demo), so a reproduction from it is the right shape in the
wrong orientation. :func:`fit_pose` instead reproduces the signature from the identity pose with
the real integrator (:func:`reproduce.reproduce.reproduce_positions`), giving points p_k, and finds the
proper rigid motion (R, c) minimising Σ_k w_k ‖y_k − (R p_k + c)‖² over all samples (Kabsch,
:func:`signature.matching.alignment.kabsch`), where y_k are the described positions. Since a reproduction
from start x₀ and frame F is x₀ + F p_k (the integrators are rigid-motion equivariant), the pose
(x₀, F) = (R p₀ + c, R) reproduces exactly that best fit.

    >>> sig = with_fitted_pose(describe(traj))      # describe → reproduce gives back traj
    >>> rep = reproduce(sig)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.reproduce.reproduce import reproduce_positions
from trajsig.reproduce.variant import Variant
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.matching.alignment import MIN_PAIRS, kabsch
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class PoseFit:
    """A fitted start pose and how well its reproduction fits the target.

    Attributes:
        start: (3,) start point (L).
        frame: (3, 3) initial frame, columns [T N B], an exact rotation.
        rms, max: distance between the reproduction from this pose and the target over the
            fitted samples (L, unweighted).
        n_pairs: samples used (finite target, positive weight).
        residuals: (M,) distance per signature sample (L), NaN where the target is NaN.
        integrator: integrator of the reproduction that was fitted.
    """

    start: np.ndarray
    frame: np.ndarray
    rms: float
    max: float
    n_pairs: int
    residuals: np.ndarray
    integrator: str


def _positions_at(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """(M, 3) positions of ``traj`` at times ``t``: its rows at equal times, linear in time in
    between (NaN next to a lost row), NaN outside its time span."""
    tt, x = np.asarray(traj.t), np.asarray(traj.xyz)
    if tt.size < 2:
        raise InputError(f"pose target trajectory needs at least 2 samples, got {tt.size}")
    tol = 1e-9 * max(float(tt[-1] - tt[0]), 1e-300)
    k = np.clip(np.searchsorted(tt, t), 1, tt.size - 1)
    t0, t1 = tt[k - 1], tt[k]
    a = ((t - t0) / (t1 - t0))[:, None]
    same0 = (np.abs(t - t0) <= tol)[:, None]
    same1 = (np.abs(t - t1) <= tol)[:, None]
    with np.errstate(invalid="ignore"):
        out = np.where(same0, x[k - 1], np.where(same1, x[k], (1 - a) * x[k - 1] + a * x[k]))
    out[(t < tt[0] - tol) | (t > tt[-1] + tol)] = np.nan
    return out


def pose_target(sig: Signature, target: np.ndarray | Trajectory | None = None) -> np.ndarray:
    """The (M, 3) positions a pose is fitted to (L); NaN rows are skipped by the fit.

    ``target``: None → ``sig.extras['xyz']`` (the described positions both estimators store:
    polyfit's fitted positions, joint's merged samples); an (M, 3) array of positions at the
    signature's samples; or a :class:`Trajectory` (e.g. the source), read at the signature's
    times (linear in time between its rows).
    """
    m = len(sig)
    if target is None:
        if "xyz" not in sig.extras:
            raise InputError("the signature stores no described positions (extras 'xyz'); "
                             "give the trajectory to fit the pose to")
        y = np.asarray(sig.extras["xyz"], dtype=np.float64)
        what = "the signature's described positions (extras 'xyz')"
    elif isinstance(target, Trajectory):
        y = _positions_at(target, np.asarray(sig.t))
        what = "the target trajectory"
        if not np.isfinite(y).all(axis=1).any():
            raise InputError("the target trajectory does not cover the signature's times "
                             f"{sig.t[0]:g}..{sig.t[-1]:g} s")
    else:
        y = np.asarray(target, dtype=np.float64)
        what = "the pose target"
    if y.shape != (m, 3):
        raise InputError(f"{what} must be ({m}, 3) positions, one per signature sample, got {y.shape}")
    if np.isinf(y).any():
        raise InputError(f"{what} contains infinite values")
    return y


def _check_weights(weights: np.ndarray | None, m: int) -> np.ndarray:
    if weights is None:
        return np.ones(m)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (m,):
        raise InputError(f"pose weights must be {m} values, one per signature sample, got {w.size}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError("pose weights must be finite and non-negative")
    return w


def rigid_fit(target: np.ndarray, points: np.ndarray, weights: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Proper rigid motion (R (3, 3), c (3,)) minimising Σ w_k ‖target_k − (R points_k + c)‖².

    Rows with NaN or zero weight are skipped; needs 3 such rows. Unequal weights use
    :func:`signature.matching.alignment.kabsch` on the weighted, weighted-centred rows mirrored (±): the
    mirrored set has zero mean, so its cross-covariance is 2 Σ w_k (p_k − p̄_w)(y_k − ȳ_w)ᵀ and
    its rotation is the weighted one.
    """
    y = np.asarray(target, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    w = np.ones(y.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    ok = np.isfinite(y).all(axis=1) & np.isfinite(p).all(axis=1) & (w > 0)
    n = int(ok.sum())
    if n < MIN_PAIRS:
        raise TooShortError(f"the pose fit needs at least {MIN_PAIRS} samples with a finite target "
                            f"and positive weight, got {n}")
    y, p, w = y[ok], p[ok], w[ok]
    if np.all(w == w[0]):
        rot, c, _ = kabsch(y, p)
        return rot, c
    cy = (w @ y) / w.sum()
    cp = (w @ p) / w.sum()
    sw = np.sqrt(w)[:, None]
    dy, dp = sw * (y - cy), sw * (p - cp)
    rot, _, _ = kabsch(np.vstack([dy, -dy]), np.vstack([dp, -dp]))
    return rot, cy - rot @ cp


def fit_pose_full(sig: Signature, target: np.ndarray | Trajectory | None = None, *,
                  integrator: str = "darboux", weights: np.ndarray | None = None,
                  speed_from: str = "auto") -> PoseFit:
    """Like :func:`fit_pose`, with the fit residuals."""
    y = pose_target(sig, target)
    w = _check_weights(weights, len(sig))
    p = reproduce_positions(sig, Variant(start=(0.0, 0.0, 0.0), frame=np.eye(3), integrator=integrator,
                                         speed_from=speed_from))
    rot, c = rigid_fit(y, p, w)
    u, _, vt = np.linalg.svd(rot)  # exact rotation against rounding
    rot = u @ vt
    start = rot @ p[0] + c
    res = np.linalg.norm(y - (p @ rot.T + c), axis=1)
    used = np.isfinite(res) & (w > 0)
    rv = res[used]
    return PoseFit(start=start, frame=rot, rms=float(np.sqrt(np.mean(rv * rv))), max=float(rv.max()),
                   n_pairs=int(used.sum()), residuals=res, integrator=integrator)


def fit_pose(sig: Signature, target: np.ndarray | Trajectory | None = None, *,
             integrator: str = "darboux", weights: np.ndarray | None = None,
             speed_from: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """The start pose whose reproduction of ``sig`` best fits ``target`` in least squares.

    Args:
        sig: the signature (M samples); its own pose is ignored.
        target: positions to retrace (see :func:`pose_target`); default the described positions
            ``sig.extras['xyz']``.
        integrator, speed_from: as in :func:`reproduce.reproduce.reproduce` (the reproduction
            fitted; use the one you will reproduce with).
        weights: (M,) non-negative weight per sample (default equal). The fit uses all samples
            with a finite target: the reproduction is accurate along the whole curve, and
            giving the noisier ``edge`` samples less weight did not help in our measurements.

    Returns:
        (start (3,), frame (3, 3) columns [T N B]) in L: ``reproduce(sig, Variant(start=start,
        frame=frame))`` is the best rigid placement of the signature's reproduction on ``target``.

    Raises:
        InputError: bad target or weights, a signature that cannot be reproduced;
        TooShortError: fewer than 3 usable samples.
    """
    f = fit_pose_full(sig, target, integrator=integrator, weights=weights, speed_from=speed_from)
    return f.start, f.frame


def with_fitted_pose(sig: Signature, target: np.ndarray | Trajectory | None = None, *,
                     integrator: str = "darboux", weights: np.ndarray | None = None,
                     speed_from: str = "auto") -> Signature:
    """``sig`` with the pose of :func:`fit_pose`, so that ``reproduce(sig)`` retraces ``target``.

    ``params`` gain ``pose = "fitted"``, ``pose_integrator``, ``pose_rms`` and ``pose_max`` (L,
    the fit's residual distances) and ``pose_pairs``; the estimator's own pose, if any, is kept
    in ``extras['frenet_start']``, ``extras['frenet_frame']`` (unless ``sig`` was fitted already).
    """
    f = fit_pose_full(sig, target, integrator=integrator, weights=weights, speed_from=speed_from)
    params = dict(sig.params)
    extras = dict(sig.extras)
    if params.get("pose") != "fitted" and sig.start is not None and sig.frame is not None:
        extras.update(frenet_start=np.asarray(sig.start), frenet_frame=np.asarray(sig.frame))
    params.update(pose="fitted", pose_integrator=integrator, pose_rms=f.rms, pose_max=f.max,
                  pose_pairs=f.n_pairs)
    return sig.replace(start=f.start, frame=f.frame, params=params, extras=extras)
