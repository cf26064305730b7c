"""How a pipeline reproduction compares with what its variant asked for: the figures of
:func:`reproduce.assess.assess_reproduction` under the ``report.json`` key names."""

from __future__ import annotations

import numpy as np

from trajsig.pipeline.json_types import JsonDict
from trajsig.reproduce.assess import Assessment, assess_reproduction, signature_positions
from trajsig.reproduce.variant import Variant
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

__all__ = ["compare_stage", "report_figures", "signature_positions"]


def report_figures(a: Assessment) -> JsonDict:
    """The ``report.json`` figures of one reproduction (docs/formats.md): ``samples``,
    ``arc_length``, ``u``, ``ubar``, ``path_length``; ``aligned_rms``, ``aligned_max``,
    ``align_scale``, ``correspondence``, ``pairs`` when aligned; ``rms``, ``max``, ``end`` (the
    equal-time errors) for a pose-preserving variant."""
    figs: JsonDict = {"samples": a.n_reproduction, "arc_length": a.arc_length, "u": a.u, "ubar": a.ubar,
                      "path_length": a.path_length}
    if a.aligned is not None:
        figs.update(aligned_rms=a.aligned.rms, aligned_max=a.aligned.max, align_scale=a.aligned.scale,
                    correspondence=a.aligned.correspondence, pairs=a.aligned.n_pairs)
    if a.equal_time is not None:
        figs.update(rms=a.equal_time.rms, max=a.equal_time.max, end=a.equal_time.end)
    return figs


def compare_stage(reference: Trajectory, ref_sig: Signature, rep: Trajectory, variant: Variant,
                  options: DescribeOptions | None = None
                  ) -> tuple[JsonDict, Signature | None, np.ndarray | None]:
    """Compare a reproduction with what its variant asked for
    (:func:`reproduce.assess.assess_reproduction` with ``variant`` and the pipeline's describe
    ``options``).

    Returns the :func:`report_figures`, the reproduction's re-described signature and the DTW
    path (L, 2): pairs (sample of the reference signature, sample of the reproduction's
    signature). A reproduction that cannot be described gives the figures ``samples``,
    ``arc_length`` and ``error``, and None twice.
    """
    try:
        a = assess_reproduction(ref_sig, rep, reference, variant=variant, options=options)
    except ValueError as e:
        return ({"samples": len(rep), "arc_length": rep.arc_length(),
                 "error": f"could not describe the reproduction: {' '.join(str(e).split())}"}, None, None)
    return report_figures(a), a.rep_sig, a.path
