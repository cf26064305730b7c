"""One reproduction assessor (Wu & Li 2010, Section 5): how a reproduction compares with the
signature it was made from and with the original trajectory.

:func:`assess_reproduction` is the only place that measures a reproduction. The pipeline
(``report.json``), ``trajsig compare``, the tests and the benchmarks read its
:class:`Assessment`; :func:`reproduce.metrics.reproduction_metrics` and
:func:`trajsig.pipeline.assess.compare_stage` only lay its fields out under their historical key
names.

What it measures, in one way for every caller:

- **ū** (Eq. 15, 2u/(P+Q) with the symmetric2 step): DTW between the *expected* signature and the
  reproduction re-described with the reference's options (no smoothing, gap policy ``fill``,
  Frenet pose). The expected signature is :meth:`Variant.expected_signature` when the variant is
  known (cut, scaled, reversed as asked), else the reference — reversed when the reproduction's
  ``sig_index`` column runs backwards.
- **Aligned position error** (L): each reproduction row against the original's position at the
  signature sample it reproduces, after the best rigid motion (a similarity when the geometry is
  scaled). The pairing comes from the reproduction's ``sig_index`` column (written by
  :func:`reproduce.reproduce.reproduce`): each row whose index is integral is paired with the
  original at that signature sample's time (nearest row) — correspondence ``index``, or
  ``resampled index`` when ``resample_step`` added rows in between, which are skipped: they
  have no exact counterpart, and a linearly interpolated reference would charge a better
  (Hermite) resampler with the reference's own chord error. Without the column (or with fewer
  than 3 exact rows) the rows are paired by
  :func:`signature.matching.compare.position_pairs` (``index``, ``time`` or ``dtw`` along the
  signature path).
- **Equal-time error** (L, pose-preserving variants only): distances at equal time stamps
  without any alignment (the faithful reproduction starts from the described pose).
- **Arc-length ratio** (reproduction / described stretch of the original, or / ∫ speed dt) and
  **frame orthonormality** (max |FᵀF − I| from the ``frame_orth_err`` column).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.reproduce.describe import describe_posed
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import reverse_signature
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import DescribeOptions, Estimator, GapPolicy, Pose
from trajsig.signature.matching.alignment import align
from trajsig.signature.matching.compare import compare_signatures, position_pairs
from trajsig.signature.matching.dtw_cost import arc_length
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

MIN_VALID = 7
"""Fewest valid reproduction samples that can be re-described and assessed."""


@dataclass(frozen=True)
class AlignedError:
    """Positions after the best rigid (or similarity) motion: ``rms``, ``max`` (L) over
    ``n_pairs`` row pairs found by ``correspondence``; ``scale`` is the fitted
    original/reproduction size ratio (1 for a rigid motion)."""

    rms: float
    max: float
    scale: float
    n_pairs: int
    correspondence: str


@dataclass(frozen=True)
class EqualTimeError:
    """Distances at equal time stamps without alignment: ``rms``, ``max`` and at the ``end`` (L)."""

    rms: float
    max: float
    end: float


@dataclass(frozen=True)
class Assessment:
    """Everything :func:`assess_reproduction` measures (lengths in the signature's unit L).

    Attributes
    ----------
    u, ubar, normalized : float
        DTW cost, ū of Eq. 15 and the cost per path step, expected signature vs reproduction.
    path_length : int
        Steps of the DTW path.
    path : ndarray of int, shape (K, 2), or None
        The DTW path as (sample of the *reference* signature, sample of ``rep_sig``), so that a
        reversed or partial reproduction is matched with the right part of the reference.
    rep_sig : Signature
        The reproduction re-described.
    estimator : str
        The estimator that re-described it.
    n_reference, n_reproduction : int
        Samples of the reference signature and of the reproduction.
    arc_length : float
        Polyline length of the reproduction (L).
    arc_length_ratio : float
        Reproduction length over the reference length (NaN when the latter is unknown).
    frame_orth_err : float or None
        max |FᵀF − I| from the reproduction's ``frame_orth_err`` column, None if absent.
    aligned : AlignedError or None
        None without an original trajectory or with fewer than 3 finite pairs.
    equal_time : EqualTimeError or None
        Only for a pose-preserving variant with equal time stamps.
    """

    u: float
    ubar: float
    normalized: float
    path_length: int
    path: np.ndarray | None
    rep_sig: Signature
    estimator: str
    n_reference: int
    n_reproduction: int
    arc_length: float
    arc_length_ratio: float
    frame_orth_err: float | None
    aligned: AlignedError | None
    equal_time: EqualTimeError | None


def _span_length(traj: Trajectory, t0: float, t1: float) -> float:
    """Polyline length of ``traj`` between times t0 and t1 (inclusive sample range)."""
    keep = (traj.t >= t0 - 1e-9) & (traj.t <= t1 + 1e-9)
    idx = np.flatnonzero(keep)
    if idx.size < 2:
        return float("nan")
    return traj.slice(int(idx[0]), int(idx[-1]) + 1).arc_length()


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


def signature_positions(sig: Signature, traj: Trajectory) -> np.ndarray:
    """(M, 3) positions of ``traj`` at the signature's sample times (nearest row)."""
    k = np.clip(np.searchsorted(traj.t, sig.t), 0, len(traj) - 1)
    k0 = np.clip(k - 1, 0, len(traj) - 1)
    pick = np.where(np.abs(traj.t[k0] - sig.t) < np.abs(traj.t[k] - sig.t), k0, k)
    return np.asarray(traj.xyz)[pick]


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


def _equal_time_error(original: Trajectory, rep: Trajectory) -> EqualTimeError | None:
    """Distances at equal times (None if there are none)."""
    ia, ib = _equal_times(original.t, rep.t)
    d = np.linalg.norm(original.xyz[ia] - rep.xyz[ib], axis=1)
    d = d[np.isfinite(d)]
    if not d.size:
        return None
    return EqualTimeError(float(np.sqrt(np.mean(d**2))), float(d.max()), float(d[-1]))


def _indexed_pairs(reference_sig: Signature, original: Trajectory, index: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The original's positions at the signature samples that reproduction rows reproduce
    exactly (integral ``index``), those rows, and the correspondence name (``index``, or
    ``resampled index`` when rows in between were skipped); None when an index lies outside the
    signature or fewer than 3 rows are integral."""
    n = len(reference_sig)
    k = np.rint(index)
    whole = np.isfinite(index) & (np.abs(index - k) < 1e-9)
    if not bool(whole.any()) or k[whole].min() < 0 or k[whole].max() > n - 1 or np.count_nonzero(whole) < 3:
        return None
    at_samples = signature_positions(reference_sig, original)
    rows = np.flatnonzero(whole)
    return at_samples[k[whole].astype(np.int64)], rows, "index" if whole.all() else "resampled index"


def _aligned_error(reference_sig: Signature, rep: Trajectory, original: Trajectory,
                   path_times: np.ndarray | None, scale: bool) -> AlignedError | None:
    """Aligned position error of ``rep`` against ``original`` (module docstring)."""
    col = rep.columns.get("sig_index")
    found = None if col is None else _indexed_pairs(reference_sig, original, np.asarray(col))
    if found is not None:
        pa, rows, used = found
        pb = np.asarray(rep.xyz)[rows]
    else:
        pairs, used = position_pairs(original, rep, "auto", path_times)
        pa, pb = np.asarray(original.xyz)[pairs[:, 0]], np.asarray(rep.xyz)[pairs[:, 1]]
    ok = np.all(np.isfinite(pa), axis=1) & np.all(np.isfinite(pb), axis=1)
    if np.count_nonzero(ok) < 3:
        return None
    al = align(pa[ok], pb[ok], scale=scale)
    return AlignedError(float(al.rms), float(al.max), float(al.scale), int(al.n_pairs), used)


def _expected(reference_sig: Signature, rep: Trajectory, variant: Variant | None
              ) -> tuple[Signature, np.ndarray]:
    """The signature the reproduction should have and, per its sample, the reference sample."""
    n = len(reference_sig)
    if variant is not None:
        return variant.expected_signature(reference_sig), variant.expected_order(n)
    col = rep.columns.get("sig_index")
    if col is not None and col.size > 1 and bool(col[-1] < col[0]):
        return reverse_signature(reference_sig), np.arange(n)[::-1].copy()
    return reference_sig, np.arange(n)


def default_options(reference_sig: Signature) -> DescribeOptions:
    """Describe options that re-describe a reproduction of ``reference_sig``: its own estimator
    when known (else polyfit), no smoothing, gap policy ``fill``, Frenet pose."""
    known = {m.value for m in Estimator}
    est = reference_sig.estimator if reference_sig.estimator in known else Estimator.POLYFIT.value
    return DescribeOptions(estimator=Estimator(est))


def assess_reproduction(reference_sig: Signature, reproduction: Trajectory,
                        original: Trajectory | None = None, *, variant: Variant | None = None,
                        options: DescribeOptions | None = None, step: str = "symmetric2",
                        window: int | float | None = None, open_ends: bool = False,
                        align_scale: bool | None = None) -> Assessment:
    """Assess a reproduction against its reference signature (and the original trajectory).

    Parameters
    ----------
    reference_sig : Signature
        The M-sample signature that was reproduced.
    reproduction : Trajectory
        N samples (L), usually with the ``sig_index`` and ``frame_orth_err`` columns of
        :func:`reproduce.reproduce.reproduce`.
    original : Trajectory, optional
        The trajectory ``reference_sig`` describes (L); enables the position errors and a
        length ratio over the described stretch.
    variant : Variant, optional
        The settings the reproduction was made with; the expected signature is then the
        reference cut, scaled and reversed as it asks, and the equal-time error is measured for
        a pose-preserving variant.
    options : DescribeOptions, optional
        How to re-describe the reproduction (estimator, window, ...); smoothing, gap policy and
        pose are always none, ``fill`` and Frenet. Default :func:`default_options`.
    step, window, open_ends
        DTW step pattern, band (samples, or a fraction of the length) and open-begin/open-end
        matching (a partial reproduction as a subsequence; the paper uses plain DTW).
    align_scale : bool, optional
        Fit a similarity instead of a rigid motion; default: when the variant scales geometry.

    Returns
    -------
    Assessment

    Raises
    ------
    InputError
        Fewer than :data:`MIN_VALID` valid samples, or a reproduction that cannot be described.
    """
    if reproduction.n_valid < MIN_VALID:
        raise InputError(f"reproduction has {reproduction.n_valid} valid samples; "
                         f"assessing it needs at least {MIN_VALID}")
    opts = (options or default_options(reference_sig)).replace(smooth=(), gaps=GapPolicy.FILL,
                                                              pose=Pose.FRENET)
    rep_sig = describe_posed(reproduction, opts)[0]
    expected, order = _expected(reference_sig, reproduction, variant)
    cmp = compare_signatures(expected, rep_sig, step=step, window=window, open_begin=open_ends,
                             open_end=open_ends)
    path = None if cmp.path is None else np.column_stack([order[cmp.path[:, 0]], cmp.path[:, 1]])
    scale = (variant is not None and variant.scales_geometry) if align_scale is None else align_scale
    aligned = None if original is None else _aligned_error(reference_sig, reproduction, original,
                                                           cmp.path_times, scale)
    equal_time = None
    if original is not None and variant is not None and variant.preserves_pose:
        equal_time = _equal_time_error(original, reproduction)
    l_ref = reference_length(reference_sig, original)
    ratio = float(reproduction.arc_length() / l_ref) if np.isfinite(l_ref) and l_ref > 0 else float("nan")
    return Assessment(u=float(cmp.u), ubar=float(cmp.ubar), normalized=float(cmp.normalized),
                      path_length=int(cmp.path_length), path=path, rep_sig=rep_sig,
                      estimator=str(opts.estimator), n_reference=len(reference_sig),
                      n_reproduction=len(reproduction), arc_length=float(reproduction.arc_length()),
                      arc_length_ratio=ratio, frame_orth_err=frame_orth_error(reproduction),
                      aligned=aligned, equal_time=equal_time)
