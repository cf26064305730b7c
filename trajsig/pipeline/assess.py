"""How a pipeline reproduction compares with what its variant asked for."""

from __future__ import annotations

import numpy as np

from trajsig.pipeline.json_types import JsonDict
from trajsig.reproduce.variant import Variant
from trajsig.signature.estimation.options import DescribeOptions, GapPolicy, Pose
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


def _expected_positions(reference: Trajectory, ref_sig: Signature, n_rep: int, variant: Variant
                        ) -> np.ndarray:
    """The reference at the signature samples in the order the reproduction visits them,
    interpolated at j·S for a ``resample_step`` S (without a gain profile)."""
    exp_xyz = signature_positions(ref_sig, reference)[variant.expected_order(len(ref_sig))]
    step = variant.resample_step
    if step is not None and variant.speed_profile is None and exp_xyz.shape[0] >= 2:
        u = np.minimum(np.arange(n_rep) * float(step), exp_xyz.shape[0] - 1)
        idx = np.arange(exp_xyz.shape[0])
        return np.column_stack([np.interp(u, idx, exp_xyz[:, j]) for j in range(3)])
    return exp_xyz


def compare_stage(reference: Trajectory, ref_sig: Signature, rep: Trajectory, variant: Variant,
                  options: DescribeOptions | None = None
                  ) -> tuple[JsonDict, Signature | None, np.ndarray | None]:
    """Compare a reproduction with what its variant asked for.

    Returns the figures, the reproduction's re-described signature and the DTW path (L, 2):
    pairs (sample of the reference signature, sample of the reproduction's signature), so that
    a reversed or partial reproduction is matched with the right part of the original. Figures:

    - ``ubar``, ``u``, ``path_length``: DTW (the paper's Eq. 15) between the reproduction's
      re-described signature (``options``' estimator, no smoothing, gap policy ``fill``) and the
      *expected* one (:meth:`Variant.expected_signature`: the reference signature cut, scaled
      and reversed as the variant asks);
    - ``aligned_rms``/``aligned_max`` (L): the expected positions (the reference at the signature
      samples, cut and reversed likewise; interpolated at j·S for ``resample_step`` S) against
      the reproduction, sample by sample when the counts agree, else along the DTW path, after
      the best rigid motion (similarity when the variant scales; ``align_scale`` = fitted
      reference/reproduction size ratio);
    - ``rms``/``max``/``end`` (L): plain distances at equal times, without alignment, for a
      pose-preserving variant (faithful: it starts from the described pose).
    """
    from trajsig.pipeline.stages import describe_stage
    from trajsig.signature.matching.alignment import align
    from trajsig.signature.matching.compare import compare_signatures

    opts = (options or DescribeOptions()).replace(smooth=(), gaps=GapPolicy.FILL, pose=Pose.FRENET)
    figs: JsonDict = {"samples": len(rep), "arc_length": rep.arc_length()}
    try:
        rep_sig = describe_stage(rep, opts)  # channels only
    except ValueError as e:
        figs["error"] = f"could not describe the reproduction: {' '.join(str(e).split())}"
        return figs, None, None
    cmp = compare_signatures(variant.expected_signature(ref_sig), rep_sig)
    figs.update(u=cmp.u, ubar=cmp.ubar, path_length=cmp.path_length)
    exp_xyz = _expected_positions(reference, ref_sig, len(rep), variant)
    rep_xyz = np.asarray(rep.xyz)
    if variant.resample_step is not None and variant.speed_profile is None and exp_xyz.shape[0] >= 2:
        pa, pb, used = exp_xyz, rep_xyz, "resampled index"
    elif exp_xyz.shape[0] == rep_xyz.shape[0]:
        pa, pb, used = exp_xyz, rep_xyz, "index"
    else:
        rep_xyz = signature_positions(rep_sig, rep)
        path = cmp.path if cmp.path is not None else np.zeros((0, 2), np.int64)
        pa, pb, used = exp_xyz[path[:, 0]], rep_xyz[path[:, 1]], "dtw"
    ok = np.all(np.isfinite(pa), axis=1) & np.all(np.isfinite(pb), axis=1)
    if np.count_nonzero(ok) >= 3:
        al = align(pa[ok], pb[ok], scale=variant.scales_geometry)
        figs.update(aligned_rms=al.rms, aligned_max=al.max, align_scale=al.scale, correspondence=used,
                    pairs=int(al.n_pairs))
    if variant.preserves_pose:
        figs.update(_equal_time_errors(reference, rep))
    path = None
    if cmp.path is not None:  # expected-signature samples -> samples of the reference signature
        orig = variant.expected_order(len(ref_sig))
        path = np.column_stack([orig[cmp.path[:, 0]], cmp.path[:, 1]])
    return figs, rep_sig, path


def _equal_time_errors(reference: Trajectory, rep: Trajectory) -> JsonDict:
    """``rms``, ``max``, ``end`` (L) of the distances at equal times (empty if none)."""
    ia, ib = _equal_times(reference.t, rep.t)
    d = np.linalg.norm(reference.xyz[ia] - rep.xyz[ib], axis=1)
    d = d[np.isfinite(d)]
    if not d.size:
        return {}
    return {"rms": float(np.sqrt(np.mean(d**2))), "max": float(d.max()), "end": float(d[-1])}


def _equal_times(ta: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (into ta, tb) of equal times (to 1e-6 of a sample interval)."""
    if len(ta) == 0 or len(tb) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    dt = np.diff(ta)
    tol = 1e-6 * (float(np.median(dt)) if dt.size else 1.0)
    k = np.clip(np.searchsorted(ta, tb), 0, len(ta) - 1)
    k0 = np.clip(k - 1, 0, len(ta) - 1)
    k = np.where(np.abs(ta[k0] - tb) < np.abs(ta[k] - tb), k0, k)
    ok = np.abs(ta[k] - tb) <= tol
    return k[ok], np.flatnonzero(ok)


def signature_positions(sig: Signature, traj: Trajectory) -> np.ndarray:
    """(M, 3) positions of ``traj`` at the signature's sample times (nearest row)."""
    k = np.clip(np.searchsorted(traj.t, sig.t), 0, len(traj) - 1)
    k0 = np.clip(k - 1, 0, len(traj) - 1)
    pick = np.where(np.abs(traj.t[k0] - sig.t) < np.abs(traj.t[k] - sig.t), k0, k)
    return np.asarray(traj.xyz)[pick]
