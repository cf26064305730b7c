"""Reproduction quality (Wu & Li 2010, Section 5): ū (Eq. 15) between the reproduction's own
signature and the reference signature, positional errors after rigid alignment, arc-length ratio
and frame orthonormality.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from trajsig.reproduce.variants import reverse_signature
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import Estimator
from trajsig.signature.matching.alignment import align
from trajsig.signature.matching.compare import compare_signatures, matching_rows, position_pairs
from trajsig.signature.matching.dtw_cost import arc_length
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


def _span_length(traj: Trajectory, t0: float, t1: float) -> float:
    """Polyline length of ``traj`` between times t0 and t1 (inclusive sample range)."""
    keep = (traj.t >= t0 - 1e-9) & (traj.t <= t1 + 1e-9)
    idx = np.flatnonzero(keep)
    if idx.size < 2:
        return float("nan")
    return traj.slice(int(idx[0]), int(idx[-1]) + 1).arc_length()


def _sample_pairs(reference_sig: Signature, reproduction: Trajectory,
                  original: Trajectory) -> np.ndarray | None:
    """(K, 2) rows (original, reproduction) reproducing the same signature sample, from the
    reproduction's ``sig_index`` column (integral values only, so resampled rows in between are
    skipped); None when the column is absent or the original lacks the signature's times."""
    col = reproduction.columns.get("sig_index")
    if col is None:
        return None
    idx = np.rint(col)
    ok = (np.abs(col - idx) < 1e-9) & (idx >= 0) & (idx < len(reference_sig))
    rows = np.flatnonzero(ok)
    if rows.size < 3:
        return None
    k = matching_rows(original.t, reference_sig.t[idx[ok].astype(np.int64)])
    return None if k is None else np.column_stack([k, rows])


def arc_length_ratio(reference: Trajectory, other: Trajectory,
                     span: tuple[float, float] | None = None) -> float:
    """Arc length of ``other`` over that of ``reference`` (dimensionless; 1 for a faithful
    reproduction). With ``span`` = (t0, t1) in s the reference is measured over its samples in
    that time span only (the stretch that ``other`` reproduces). NaN if the reference length is
    not positive."""
    l_ref = reference.arc_length() if span is None else _span_length(reference, *span)
    if not (np.isfinite(l_ref) and l_ref > 0):
        return float("nan")
    return float(other.arc_length() / l_ref)


def frame_orth_error(traj: Trajectory) -> float | None:
    """max |FᵀF − I| over the trajectory's ``frame_orth_err`` column (written by
    :func:`reproduce.reproduce.reproduce`); None when the column is absent or all NaN."""
    col = traj.columns.get("frame_orth_err")
    if col is None or not bool(np.isfinite(col).any()):
        return None
    return float(np.nanmax(col))


def reference_length(reference_sig: Signature, original: Trajectory | None = None) -> float:
    """Arc length (L) of the described stretch: from the original's samples within the
    signature's time span when given, else ∫ speed dt of the signature (NaN if neither)."""
    if original is not None:
        return _span_length(original, float(reference_sig.t[0]), float(reference_sig.t[-1]))
    try:
        return arc_length(reference_sig)
    except InputError:  # no (usable) speed channel
        return float("nan")


def reproduction_metrics(reference_sig: Signature, reproduction: Trajectory,
                         original: Trajectory | None = None, *, estimator: str | None = None,
                         describe_options: Mapping[str, Any] | None = None,
                         step: str = "symmetric2", window: int | float | None = None,
                         open_ends: bool = False, align_scale: bool = False) -> dict[str, Any]:
    """Quality of a reproduction against its reference signature (and original trajectory).

    The reproduction is described with ``estimator`` (default: the reference's own estimator if
    it is ``polyfit`` or ``joint``, else ``polyfit``) and matched to ``reference_sig`` by DTW
    (:func:`signature.matching.compare.compare_signatures`) — to the reversed reference when the
    reproduction's ``sig_index`` column runs backwards (a ``reverse=True`` reproduction).

    Returns a dict with ``u``, ``ubar`` (Eq. 15, 2u/(P+Q) with the default symmetric2 step: see
    signature.matching.dtw), ``normalized``, ``path_length``; ``rms``, ``max`` (L) and ``n_pairs`` of the
    positions after the best rigid motion (``original`` given; rows paired through the
    reproduction's ``sig_index`` column — the original's row at that signature sample's time — or
    else by :func:`signature.matching.compare.position_pairs`), otherwise None; ``align_scale`` fits a
    similarity instead (for scaled variants); ``open_ends`` matches a partial reproduction as a
    subsequence of the reference (open-begin/open-end DTW; the paper uses plain DTW);
    ``arc_length_ratio`` (reproduction / described stretch of the original, or / ∫ speed dt);
    ``frame_orth_err`` (max |FᵀF − I| from the reproduction's ``frame_orth_err`` column, NaN if
    absent); ``n_reference``, ``n_reproduction``, ``estimator``.
    """
    from trajsig.signature.estimation.describe import describe  # lazy: estimator stack

    if estimator is None:
        known = {m.value for m in Estimator}
        estimator = reference_sig.estimator if reference_sig.estimator in known else Estimator.POLYFIT.value
    if reproduction.n_valid < 7:
        raise InputError(f"reproduction has {reproduction.n_valid} valid samples; metrics need at least 7")
    rep_sig = describe(reproduction, estimator=estimator, **dict(describe_options or {}))
    col = reproduction.columns.get("sig_index")
    reversed_rep = col is not None and col.size > 1 and bool(col[-1] < col[0])
    target = reverse_signature(reference_sig) if reversed_rep else reference_sig
    cmp = compare_signatures(rep_sig, target, step=step, window=window, open_begin=open_ends,
                             open_end=open_ends)
    out: dict[str, Any] = {
        "u": float(cmp.u), "ubar": float(cmp.ubar), "normalized": float(cmp.normalized),
        "path_length": int(cmp.path_length), "rms": None, "max": None, "n_pairs": None,
        "n_reference": len(reference_sig), "n_reproduction": len(reproduction), "estimator": estimator,
    }
    if original is not None:
        pairs, mode = _sample_pairs(reference_sig, reproduction, original), "signature_index"
        if pairs is None:
            times = None if cmp.path_times is None else cmp.path_times[:, ::-1]
            pairs, mode = position_pairs(original, reproduction, "auto", times)
        al = align(original.xyz[pairs[:, 0]], reproduction.xyz[pairs[:, 1]], scale=align_scale)
        out.update(rms=float(al.rms), max=float(al.max), n_pairs=int(al.n_pairs), correspondence=mode)
    l_ref = reference_length(reference_sig, original)
    out["arc_length_ratio"] = float(reproduction.arc_length() / l_ref) if np.isfinite(l_ref) and l_ref > 0 \
        else float("nan")
    orth = frame_orth_error(reproduction)
    out["frame_orth_err"] = float("nan") if orth is None else orth
    return out
