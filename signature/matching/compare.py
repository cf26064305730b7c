"""Compare two signatures (DTW, Wu & Li 2010 Eq. 15) or two trajectories (DTW on their
signatures plus positional errors after rigid alignment).

``compare_signatures`` turns both signatures into DTW features (:mod:`signature.matching.dtw_cost`) and
runs :func:`signature.matching.dtw.dtw`. Samples whose features are all NaN are left out of the DTW; the
returned path indexes the *signature samples* (0..M−1) either way.

``compare_trajectories`` describes each trajectory (``signature.estimation.describe.describe``), compares the
signatures, and reports the RMS and maximum distance between corresponding positions after the
best rigid motion (Kabsch; similarity with ``align_scale``). Correspondence (``correspondence``):

- ``"index"``: row k of a ↔ row k of b (needs equal lengths);
- ``"time"``: rows with the same time stamp (the shorter's times must all occur in the longer —
  the case of a reproduction, which keeps the signature's times, against its original);
- ``"dtw"``: along the signature DTW path, each signature sample mapped to the trajectory row
  nearest its time; every path cell is one pair (a sample matched several times counts several
  times);
- ``"auto"`` (default): ``index`` when the lengths are equal, else ``time`` when the times nest,
  else ``dtw``. This assumes sample-to-sample correspondence whenever the time stamps allow it —
  right for a trajectory against its own reproduction (same time stamps, possibly fewer
  samples). For two *independent* recordings pass ``"dtw"``, which pairs positions by shape
  rather than by sample number or time.

Lost (NaN) rows never enter the alignment.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.matching.alignment import align
from trajsig.signature.matching.dtw import dtw
from trajsig.signature.matching.dtw_cost import (
    DEFAULT_SCALING,
    FeatureScaling,
    feature_se,
    inverse_variance_weights,
    mask_uncertain,
    resample_arc_length,
    resolve_length,
    signature_features,
)
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

MIN_VALID_SAMPLES = 7
CORRESPONDENCES = ("auto", "index", "time", "dtw")


@dataclass(frozen=True, eq=False)
class ComparisonResult:
    """Outcome of :func:`compare_signatures` / :func:`compare_trajectories`.

    Attributes:
        kind: ``"signature"`` or ``"trajectory"``.
        u, ubar, normalized, path_length: as :class:`signature.matching.dtw.DTWResult` (feature units;
            dimensionless with the default arc-length normalisation).
        path: (L, 2) int64 signature-sample indices (i in a, j in b), or None.
        path_times: (L, 2) float64 times in s of the path's samples, or None.
        n_a, n_b: number of signature samples; b_start, b_end: matched span of b (samples).
        step, metric, window: DTW settings (window in samples of b, or None).
        length_a, length_b: ℓ used to normalise each signature (L), or None.
        scaling: the channel scaling as a dict.
        rms, max: positional errors after alignment (L), trajectories only (else None).
        n_pairs: number of position pairs in the alignment (trajectories only).
        correspondence: how positions were paired (trajectories only).
        align_scale: fitted similarity scale (1.0 for rigid; trajectories only).
        pairs: (K, 2) int64 trajectory row pairs used for rms/max (trajectories only).
        p, q: the lengths P, Q in ū = 2u/(P+Q): samples that entered the DTW (those with a
            finite feature; with open ends q is the matched span of b).
    """

    kind: str
    u: float
    ubar: float
    normalized: float
    path_length: int
    path: np.ndarray | None
    path_times: np.ndarray | None
    n_a: int
    n_b: int
    b_start: int
    b_end: int
    step: str
    metric: str
    window: int | None
    length_a: float | None
    length_b: float | None
    scaling: Mapping[str, Any]
    rms: float | None = None
    max: float | None = None
    n_pairs: int | None = None
    correspondence: str | None = None
    align_scale: float | None = None
    pairs: np.ndarray | None = None
    p: int = 0
    q: int = 0

    def to_dict(self, include_path: bool = False) -> dict[str, Any]:
        """JSON-serialisable dict: ``u``, ``ubar``, ``path_length`` ... (``path`` on request)."""
        d: dict[str, Any] = {
            "kind": self.kind, "u": self.u, "ubar": self.ubar, "normalized": self.normalized,
            "path_length": self.path_length, "n_a": self.n_a, "n_b": self.n_b,
            "b_start": self.b_start, "b_end": self.b_end, "step": self.step, "metric": self.metric,
            "window": self.window, "length_a": self.length_a, "length_b": self.length_b,
            "scaling": dict(self.scaling), "P": self.p, "Q": self.q,
        }
        if self.kind == "trajectory":
            d.update(rms=self.rms, max=self.max, n_pairs=self.n_pairs,
                     correspondence=self.correspondence, align_scale=self.align_scale)
        if include_path and self.path is not None:
            d["path"] = self.path.tolist()
        return d


def resolve_window(window: int | float | None, p_n: int, q_n: int) -> int | None:
    """Window in samples: an int as is; a float in (0, 1) as a fraction of max(P, Q)."""
    if window is None:
        return None
    if isinstance(window, float) and not window.is_integer():
        if not 0.0 < window < 1.0:
            raise InputError(f"window fraction must be in (0, 1), got {window!r}")
        return max(1, round(window * max(p_n, q_n)))
    w = int(window)
    if w < 0:
        raise InputError(f"window must be non-negative, got {window!r}")
    return w


def _joint_scaling(a: Signature, b: Signature, scaling: FeatureScaling) -> FeatureScaling:
    """Resolve ``length="auto"`` for the pair: arc length only when *both* have speed."""
    if scaling.length == "auto":
        both = a.speed is not None and b.speed is not None
        return scaling.with_(length="arc" if both else "none")
    return scaling


def compare_signatures(a: Signature, b: Signature, *, scaling: FeatureScaling | None = None,
                       step: str = "symmetric2", window: int | float | None = None,
                       open_begin: bool = False, open_end: bool = False, metric: str = "l2",
                       return_path: bool = True, arc_resample: bool = False,
                       se_weights: bool = False, se_mask: float | None = None) -> ComparisonResult:
    """DTW between two signatures' features (``a`` is the query in open-end modes).

    The default scaling (``DEFAULT_SCALING``) normalises by each signature's arc length when
    both carry ``speed`` (similarity-invariant), else compares in 1/L units; see
    :mod:`signature.matching.dtw_cost`. In open-end (subsequence) modes an arc-length normalisation uses
    b's length for both, since a is only part of b. ``window``: samples of b, or a fraction of
    max(P, Q) if a float in (0, 1). ``arc_resample`` first resamples each signature uniformly in
    arc length (same sample count; :func:`signature.matching.dtw_cost.resample_arc_length`) — the path and
    ``n_a``/``n_b`` then refer to the resampled samples, ``path_times`` to interpolated times.
    ``se_mask``: values whose feature standard error exceeds ``se_mask`` × the channel's spread
    are left out (:func:`signature.matching.dtw_cost.mask_uncertain`; where κ is, the sample),
    off by default (None). ``se_weights``: weight the channels of this comparison by inverse variance
    (:func:`signature.matching.dtw_cost.inverse_variance_weights` of both signatures' feature
    standard errors, times ``scaling.weights``); off by default (bench/results/se_weighting.md:
    it did not help matching on the noisy test curves). Both need the signatures' ``*_se`` and
    are ignored with ``arc_resample`` (the resampled signature carries none).
    """
    if arc_resample:
        a, b = resample_arc_length(a), resample_arc_length(b)
    sc = _joint_scaling(a, b, DEFAULT_SCALING if scaling is None else scaling)
    len_a = resolve_length(a, sc)
    len_b = resolve_length(b, sc)
    if (open_begin or open_end) and sc.length == "arc":
        len_a = len_b  # subsequence: a is part of b, so both are normalised by b's length
    fa = signature_features(a, sc, length=len_a)
    fb = signature_features(b, sc, length=len_b)
    if se_mask is not None and not arc_resample:
        fa = mask_uncertain(fa, feature_se(a, sc, length=len_a), se_mask)
        fb = mask_uncertain(fb, feature_se(b, sc, length=len_b), se_mask)
    ia = np.flatnonzero(~np.isnan(fa).all(axis=1))
    ib = np.flatnonzero(~np.isnan(fb).all(axis=1))
    if ia.size == 0:
        raise InputError("signature a has no sample with a finite channel")
    if ib.size == 0:
        raise InputError("signature b has no sample with a finite channel")
    win = resolve_window(window, ia.size, ib.size)
    weights = np.asarray(sc.weights)
    if se_weights and not arc_resample:
        sa, sb = feature_se(a, sc, length=len_a), feature_se(b, sc, length=len_b)
        if sa is not None and sb is not None:
            weights = inverse_variance_weights(sa[ia], sb[ib], sc.weights)
    res = dtw(fa[ia], fb[ib], step=step, window=win, open_begin=open_begin, open_end=open_end,
              return_path=return_path, metric=metric, weights=weights)
    path = None
    path_times = None
    if res.path is not None:
        path = np.column_stack([ia[res.path[:, 0]], ib[res.path[:, 1]]])
        path_times = np.column_stack([a.t[path[:, 0]], b.t[path[:, 1]]])
    return ComparisonResult(
        kind="signature", u=res.u, ubar=res.ubar, normalized=res.normalized,
        path_length=res.path_length, path=path, path_times=path_times, n_a=len(a), n_b=len(b),
        b_start=int(ib[res.b_start]), b_end=int(ib[res.b_end]), step=step, metric=metric,
        window=win, length_a=len_a, length_b=len_b, scaling=sc.to_dict(), p=int(ia.size),
        q=int(res.b_end - res.b_start + 1) if (open_begin or open_end) else int(ib.size),
    )


def _check_trajectory(traj: Trajectory, name: str) -> None:
    n = traj.n_valid
    if n == 0:
        raise TooShortError(f"trajectory {name} has no valid sample (all positions are NaN)")
    if n < MIN_VALID_SAMPLES:
        raise TooShortError(f"trajectory {name} has {n} valid samples; at least {MIN_VALID_SAMPLES} "
                            "are needed")


def _nearest_rows(t_traj: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Index of the trajectory row nearest each query time."""
    k = np.clip(np.searchsorted(t_traj, t_query), 1, max(1, t_traj.size - 1))
    if t_traj.size == 1:
        return np.zeros(t_query.size, np.int64)
    left = t_traj[k - 1]
    right = t_traj[k]
    return np.where(np.abs(t_query - left) <= np.abs(right - t_query), k - 1, k).astype(np.int64)


def matching_rows(t_traj: np.ndarray, t_query: np.ndarray) -> np.ndarray | None:
    """Index of the sample of ``t_traj`` (s, increasing) at each query time, or None unless every
    query time occurs in ``t_traj`` (within 1e-6 of its median sampling interval)."""
    dt = np.diff(t_traj)
    tol = 1e-6 * (float(np.median(dt)) if dt.size else 1.0)
    k = _nearest_rows(t_traj, t_query)
    if not np.all(np.abs(t_traj[k] - t_query) <= tol):
        return None
    return k


def _time_pairs(a: Trajectory, b: Trajectory) -> np.ndarray | None:
    """Row pairs with equal times if the shorter trajectory's times all occur in the longer."""
    short, long_, swap = (a, b, False) if len(a) <= len(b) else (b, a, True)
    k = matching_rows(long_.t, short.t)
    if k is None:
        return None
    rows = np.arange(len(short))
    return np.column_stack([k, rows]) if swap else np.column_stack([rows, k])


def position_pairs(a: Trajectory, b: Trajectory, correspondence: str,
                   sig_path_times: np.ndarray | None) -> tuple[np.ndarray, str]:
    """(K, 2) row pairs between ``a`` and ``b`` under ``correspondence`` and the name used."""
    if correspondence not in CORRESPONDENCES:
        raise InputError(f"correspondence must be one of {', '.join(CORRESPONDENCES)}, "
                         f"got {correspondence!r}")
    mode = correspondence
    if mode == "auto":
        if len(a) == len(b):
            mode = "index"
        elif _time_pairs(a, b) is not None:
            mode = "time"
        else:
            mode = "dtw"
    if mode == "index":
        if len(a) != len(b):
            raise InputError(f"correspondence 'index' needs equal lengths, got {len(a)} and {len(b)} samples")
        rows = np.arange(len(a))
        return np.column_stack([rows, rows]), mode
    if mode == "time":
        pairs = _time_pairs(a, b)
        if pairs is None:
            raise InputError("correspondence 'time': the shorter trajectory's times do not all occur "
                             "in the longer one")
        return pairs, mode
    if sig_path_times is None:
        raise InputError("correspondence 'dtw' needs the DTW path")
    pairs = np.column_stack([_nearest_rows(a.t, sig_path_times[:, 0]),
                             _nearest_rows(b.t, sig_path_times[:, 1])])
    return pairs, mode


def compare_trajectories(a: Trajectory, b: Trajectory, *, estimator: str = "polyfit",
                         describe_options: Mapping[str, Any] | None = None,
                         scaling: FeatureScaling | None = None, step: str = "symmetric2",
                         window: int | float | None = None, metric: str = "l2",
                         correspondence: str = "auto", align_scale: bool = False,
                         open_begin: bool = False, open_end: bool = False, arc_resample: bool = False,
                         return_path: bool = True, se_mask: float | None = None,
                         names: tuple[str, str] = ("a", "b")) -> ComparisonResult:
    """Describe both trajectories, DTW their signatures, and measure positions after alignment.

    Args:
        a, b: trajectories (b is aligned onto a); each needs ≥ 7 valid samples.
        estimator, describe_options: passed to ``signature.estimation.describe.describe_segments``; a
            trajectory with gaps longer than ``max_gap`` is described on its longest stretch.
        scaling, step, window, metric: as :func:`compare_signatures`.
        correspondence: ``auto``/``index``/``time``/``dtw`` (module docstring).
        align_scale: fit a similarity (uniform scale) instead of a rigid motion.
        open_begin, open_end: subsequence DTW (``a`` a part of ``b``); with ``auto``
            correspondence the positions are then paired along the DTW path.
        arc_resample: DTW on signatures resampled uniformly in arc length.
        names: how error messages name the two trajectories (e.g. their file names).

    Returns a ComparisonResult with ``rms`` and ``max`` in the trajectories' length unit.
    """
    from trajsig.signature.estimation.describe import (
        describe_segments,  # lazy: the estimator stack is heavier
    )

    _check_trajectory(a, names[0])
    _check_trajectory(b, names[1])
    if correspondence not in CORRESPONDENCES:
        raise InputError(f"correspondence must be one of {', '.join(CORRESPONDENCES)}, "
                         f"got {correspondence!r}")
    opts = dict(describe_options or {})
    sigs = []
    for traj, name in ((a, names[0]), (b, names[1])):
        try:
            # lost tracking splits a trajectory at gaps longer than max_gap: its signature is that
            # of the longest stretch (the whole trajectory when there is no long gap)
            segs = describe_segments(traj, estimator=estimator, **opts)
            sigs.append(max(segs, key=len))
        except InputError as e:
            raise type(e)(f"trajectory {name}: {e}") from None
    sa, sb = sigs
    need_path = return_path or correspondence in ("auto", "dtw")
    sig = compare_signatures(sa, sb, scaling=scaling, step=step, window=window, metric=metric,
                             open_begin=open_begin, open_end=open_end, return_path=need_path,
                             arc_resample=arc_resample, se_mask=se_mask)
    if correspondence == "auto" and (open_begin or open_end):
        correspondence = "dtw"
    pairs, mode = position_pairs(a, b, correspondence, sig.path_times)
    al = align(a.xyz[pairs[:, 0]], b.xyz[pairs[:, 1]], scale=align_scale)
    return ComparisonResult(
        kind="trajectory", u=sig.u, ubar=sig.ubar, normalized=sig.normalized,
        path_length=sig.path_length, path=sig.path if return_path else None,
        path_times=sig.path_times if return_path else None, n_a=sig.n_a, n_b=sig.n_b,
        b_start=sig.b_start, b_end=sig.b_end, step=sig.step, metric=sig.metric, window=sig.window,
        length_a=sig.length_a, length_b=sig.length_b, scaling=sig.scaling, rms=al.rms, max=al.max,
        n_pairs=al.n_pairs, correspondence=mode, align_scale=al.scale, pairs=pairs, p=sig.p, q=sig.q,
    )
