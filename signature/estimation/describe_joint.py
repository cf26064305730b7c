"""The ``joint`` estimator's describe path (:func:`describe.describe` with ``estimator='joint'``):
merge stationary samples, the joint-invariant stencils, their standard errors, degenerate cases and
the start frame, as the fields of a Signature."""

from __future__ import annotations

from typing import Any

import numpy as np
from trajsig.signature.errors import TooShortError
from trajsig.signature.estimation import degenerate as dg
from trajsig.signature.estimation.describe_common import (
    KAPPA_FLOOR_FACTOR,
    MIN_SAMPLES,
    _first_frame,
    _masked_se,
)
from trajsig.signature.estimation.joint import LOST as JOINT_LOST
from trajsig.signature.estimation.joint import joint_se, joint_signature
from trajsig.signature.estimation.noise import extent, noise_sigma
from trajsig.signature.gaps import merge_stationary
from trajsig.signature.trajectory import Trajectory


def _describe_joint(traj: Trajectory, sign_cont: bool, sigma: float | None,
                    max_rel_se: float) -> dict[str, Any]:
    xyz = traj.xyz
    if sigma is None:
        sigma = noise_sigma(xyz, t=traj.t)
    ext = extent(xyz)
    chord = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    # merge only samples much closer than the typical spacing (σ may be overestimated on short,
    # coarse trajectories, where the curve itself reads as noise)
    eps = min(max(3.0 * sigma, 1e-9 * ext), 0.1 * float(np.median(chord)))
    merged = merge_stationary(traj, eps)
    mt = merged.traj
    if len(mt) < MIN_SAMPLES:
        raise TooShortError(
            f"trajectory has {len(mt)} distinct samples after merging stationary ones "
            f"(closer than {eps:.3g}); the joint estimator needs at least {MIN_SAMPLES}"
        )
    r = joint_signature(mt.t, mt.xyz)
    keep = np.arange(JOINT_LOST, len(mt) - JOINT_LOST)
    h = np.diff(mt.xyz, axis=0)
    hn = np.linalg.norm(h, axis=1)
    hbar = np.concatenate([[hn[0]], 0.5 * (hn[:-1] + hn[1:]), [hn[-1]]])[keep]
    # curvature noise of the Menger stencil ≈ σ/h² (§3)
    kappa_floor = np.maximum(KAPPA_FLOOR_FACTOR * sigma / hbar**2, 1e-9 / max(ext, 1e-300))
    weak = dg.tau_undefined(r.kappa, kappa_floor)  # frame and sign choice only
    se = joint_se(mt.t, mt.xyz, float(sigma))
    undefined = dg.tau_uncertain(r.kappa, r.tau, se[:, 2], max_rel_se, 1e-9 / max(ext, 1e-300))
    kappa, kappa_s = r.kappa, r.kappa_s
    sign = np.ones(keep.size)
    if sign_cont:
        kappa, kappa_s, sign = dg.sign_continuous(kappa, kappa_s, r.binormal, ~weak)
    tau, tau_s = dg.mask_torsion(r.tau, r.tau_s, undefined)
    t0 = r.frame[:, 0]
    if np.all(np.isfinite(r.frame)) and not weak[0]:
        frame = _first_frame((r.frame * np.array([1.0, sign[0], sign[0]]))[None], np.array([True]))
    else:  # circle frame undefined at the start: normal from the first defined binormal
        cand = np.zeros((keep.size, 3, 3))
        cand[:, :, 0] = t0
        cand[:, :, 1] = np.nan_to_num(np.cross(r.binormal, t0))
        ok = ~weak & np.all(np.isfinite(r.binormal), axis=1)
        ok[0] = False
        frame = _first_frame(cand, ok)
    first_src = merged.first
    n_src = len(traj)
    lost_start = int(first_src[keep[0]])
    lost_end = int(n_src - first_src[keep[-1] + 1])
    params = {"noise_sigma": float(sigma), "merge_eps": float(eps), "merged_samples": int(n_src - len(mt)),
              "kappa_floor_factor": KAPPA_FLOOR_FACTOR, "max_rel_se": float(max_rel_se)}
    extras = {"turning_angle": dg.turning_angles(mt.xyz)[keep], "ds": r.ds,
              "source_index": first_src[keep].astype(np.int64), "dwell": merged.dwell[keep],
              "xyz": mt.xyz[keep]}
    ds_samp = dg.sample_spacing(mt.t[keep], r.speed)
    return {
        "t": mt.t[keep], "kappa": kappa, "kappa_s": kappa_s, "tau": tau, "tau_s": tau_s,
        "speed": r.speed, "start": mt.xyz[keep[0]], "frame": frame, "lost_start": lost_start,
        "lost_end": lost_end, "params": params, **_masked_se(se, kappa, kappa_s, tau, tau_s, r.speed),
        "flags": {"tau_undefined": undefined, "corner": dg.corner_flags(kappa, ds_samp),
                  "stop": merged.dwell[keep] > 0},
        "extras": extras, "keep": first_src[keep],
    }
