"""The post-tracking stages: smooth → describe → reproduce → compare, each a plain function of
frozen inputs; :func:`process_trajectory` chains them."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping

import numpy as np

from trajsig.pipeline.assess import compare_stage
from trajsig.pipeline.config import PipelineConfig, Processed, VariantResult
from trajsig.reproduce.describe import describe_posed
from trajsig.reproduce.reproduce import reproduce_full
from trajsig.reproduce.variant import Variant
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.describe_path import smooth_trajectory
from trajsig.signature.estimation.options import DescribeOptions, GapPolicy, Pose
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

Reproduced = tuple[Trajectory, np.ndarray | None]
"""A reproduction and its moving frames (M, 3, 3), None when resampled."""


def smooth_stage(traj: Trajectory, options: DescribeOptions) -> Trajectory:
    """The tracked trajectory through the options' smoothing chain (lost samples stay lost)."""
    return smooth_trajectory(traj, options)


def describe_stage(traj: Trajectory, options: DescribeOptions | None = None) -> Signature:
    """The generalized signature S = [κ, κ_s, τ, τ_s] (+ speed) of ``traj`` (already smoothed:
    the options' smoothing chain is not applied again).

    Gap policy ``fill`` bridges runs of up to ``max_gap`` lost samples and fails on a longer gap;
    ``longest`` describes the longest segment between longer gaps (``params['source_start']``/
    ``source_stop``). Pose ``fitted`` stores the pose whose reproduction retraces the described
    positions (:func:`reproduce.pose.with_fitted_pose`), so the faithful variant gives back the
    original; ``frenet`` keeps the estimator's Frenet pose (cheaper, when only the channels are
    compared).
    """
    opts = (options or DescribeOptions(gaps=GapPolicy.FILL, pose=Pose.FITTED)).replace(smooth=())
    if opts.gaps is GapPolicy.ALL:
        raise InputError("the describe stage gives one signature: gap policy fill or longest")
    return describe_posed(traj, opts)[0]


def reproduce_stage(sig: Signature, variants: Mapping[str, Variant]) -> dict[str, Reproduced | str]:
    """Each variant's reproduction and its moving frames (M, 3, 3) (None if resampled), or the
    error message of a variant that could not be reproduced (the first, primary one raises)."""
    out: dict[str, Reproduced | str] = {}
    for i, (name, variant) in enumerate(variants.items()):
        try:
            r = reproduce_full(sig, variant)
        except ValueError as e:
            if i == 0:
                raise InputError(f"reproduction variant {name!r}: {e}") from None
            out[name] = " ".join(str(e).split())
            continue
        frames = r.frames if r.frames.shape[0] == len(r.trajectory) else None
        out[name] = (r.trajectory, frames)
    return out


class _Timer:
    """Named stage timings (s)."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self.say, self.timings = say, {}
        self._name, self._t0 = "", 0.0

    def start(self, name: str, message: str) -> None:
        self.stop()
        self.say(message)
        self._name, self._t0 = name, time.perf_counter()

    def stop(self) -> None:
        if self._name:
            self.timings[self._name] = time.perf_counter() - self._t0
            self._name = ""


def compare_variants(smoothed: Trajectory, sig: Signature, reps: Mapping[str, Reproduced | str],
                     config: PipelineConfig, say: Callable[[str], None]
                     ) -> tuple[dict[str, VariantResult], dict[str, str]]:
    """Every reproduced variant compared with what it asked for; (results, failed messages)."""
    results: dict[str, VariantResult] = {}
    failed: dict[str, str] = {}
    for name, item in reps.items():
        if isinstance(item, str):
            say(f"variant {name} could not be reproduced: {item}")
            failed[name] = item
            continue
        rep, frames = item
        variant = config.variants[name]
        figs, rep_sig, path = compare_stage(smoothed, sig, rep, variant, config.describe)
        figs = {"parameters": variant.parameters(), **figs}
        results[name] = VariantResult(rep, frames, rep_sig, figs, path)
    return results, failed


def process_trajectory(traj: Trajectory, config: PipelineConfig,
                       progress: Callable[[str], None] | None = None, units: str | None = None) -> Processed:
    """smooth → describe → reproduce → compare on an already tracked trajectory; ``units`` is the
    trajectory's length unit, carried by the signature (None: the signature's default)."""
    timer = _Timer(progress or (lambda _msg: None))
    smoothing = " + ".join(str(s.method) for s in config.describe.smooth) or "none"
    timer.start("smooth", f"smoothing ({smoothing})")
    smoothed = smooth_stage(traj, config.describe)
    timer.start("describe", f"describing ({config.describe.estimator})")
    sig = describe_stage(smoothed, config.describe)
    if units is not None:
        sig = dataclasses.replace(sig, units=units)
    timer.start("reproduce", f"reproducing {len(config.variants)} variant(s)")
    reps = reproduce_stage(sig, config.variants)
    timer.start("compare", "comparing")
    results, failed = compare_variants(smoothed, sig, reps, config, timer.say)
    timer.stop()
    return Processed(smoothed, sig, results, timer.timings, failed)
