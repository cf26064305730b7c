"""The one describe path: smooth → split at gaps → describe (Wu & Li 2010, Sections 2 and 6.1).

Used by ``trajsig describe``, the pipeline's describe stage and class learning/recognition
(:func:`signature.classes.classify.describe_for_class`); the stored pose is chosen afterwards
(:func:`reproduce.describe.describe_posed`, which needs the reproduction stage for ``fitted``).
"""

from __future__ import annotations

import numpy as np
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.estimation.describe import MIN_SAMPLES, describe
from trajsig.signature.estimation.options import DescribeOptions, GapPolicy
from trajsig.signature.gaps import Segment, split_segments
from trajsig.signature.signature_type import Signature
from trajsig.signature.smoothing import chain
from trajsig.signature.trajectory import Trajectory


def smooth_trajectory(traj: Trajectory, options: DescribeOptions) -> Trajectory:
    """``traj`` through the options' smoothing chain (N samples kept).

    A smoother may return NaN where it cannot act (the wavelet smoother on a coordinate whose
    finest details are all zero, e.g. a constant quantised channel: threshold 0, 0/0); such values
    keep their unsmoothed value rather than losing the sample.
    """
    if not options.smooth:
        return traj
    sm = chain(traj, options.smooth)
    bad = np.isnan(sm.xyz) & ~np.isnan(traj.xyz)
    return sm.with_xyz(np.where(bad, traj.xyz, sm.xyz)) if bad.any() else sm


def _fit_window(options: DescribeOptions, n: int) -> DescribeOptions:
    """A fixed window longer than the n-sample segment shortened to the longest odd one that fits
    (at least :data:`MIN_SAMPLES`), the degree capped at window − 1."""
    w = options.window
    if w is None or w <= n:
        return options
    w_new = max(n if n % 2 else n - 1, MIN_SAMPLES)
    deg = options.degree if options.degree is None else min(options.degree, w_new - 1)
    return options.replace(window=w_new, degree=deg)


def _describe_segment(seg: Segment, k: int, n_segments: int, n_source: int,
                      options: DescribeOptions) -> Signature:
    opts = _fit_window(options, len(seg.traj))
    sig = describe(seg.traj, opts.estimator, window=opts.window, degree=opts.degree,
                   sign_continuous=opts.sign_continuous, max_gap=opts.max_gap, noise=opts.noise,
                   max_rel_se=opts.max_rel_se)
    params = dict(sig.params)
    params.update({"source_start": seg.start, "source_stop": seg.stop, "segment": k,
                   "n_segments": n_segments, "n_source": n_source})
    return sig.replace(params=params)


def describe_trajectory(traj: Trajectory, options: DescribeOptions | None = None) -> list[Signature]:
    """Describe a (possibly gappy) trajectory by the options; Frenet pose (``params['pose']``).

    Parameters
    ----------
    traj : Trajectory
        N samples (t in s, positions in L); lost samples NaN.
    options : DescribeOptions, optional
        Default :class:`DescribeOptions` ().

    Returns
    -------
    list of Signature
        ``fill``: one signature of the whole trajectory (a gap longer than ``max_gap`` raises);
        ``longest``: one, of the segment with the most valid samples; ``all``: one per segment in
        time order. Segment signatures carry ``params['source_start']``/``source_stop``.

    Raises
    ------
    InputError
        All samples lost, a long gap under ``fill``, bad parameters.
    TooShortError
        No segment with at least 7 valid samples.
    """
    opts = options or DescribeOptions()
    sm = smooth_trajectory(traj, opts)
    if opts.gaps is GapPolicy.FILL:
        sig = describe(sm, opts.estimator, window=opts.window, degree=opts.degree,
                       sign_continuous=opts.sign_continuous, max_gap=opts.max_gap, noise=opts.noise,
                       max_rel_se=opts.max_rel_se)
        return [sig]
    if len(sm) == 0 or sm.n_valid == 0:
        raise InputError("trajectory has no valid samples (all positions are NaN)")
    segs = split_segments(sm, opts.max_gap, min_samples=MIN_SAMPLES)
    if not segs:
        raise TooShortError(f"no segment of the trajectory has {MIN_SAMPLES} valid samples between "
                            f"gaps longer than max_gap = {opts.max_gap}")
    if opts.gaps is GapPolicy.LONGEST:
        k = max(range(len(segs)), key=lambda i: segs[i].traj.n_valid)
        return [_describe_segment(segs[k], k, len(segs), len(traj), opts)]
    return [_describe_segment(s, k, len(segs), len(traj), opts) for k, s in enumerate(segs)]
