"""Reproduction quality as a flat dict (Wu & Li 2010, Section 5): the fields of
:func:`reproduce.assess.assess_reproduction` under the key names the tests and benchmarks have
always read (``rms``/``max`` are the *aligned* position errors here).
"""

from __future__ import annotations

from typing import TypedDict

from trajsig.reproduce.assess import (
    arc_length_ratio,
    assess_reproduction,
    frame_orth_error,
    reference_length,
)
from trajsig.reproduce.variant import Variant
from trajsig.signature.estimation.options import DescribeOptions, Estimator
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

__all__ = ["Metrics", "arc_length_ratio", "frame_orth_error", "reference_length", "reproduction_metrics"]


class Metrics(TypedDict, total=False):
    """The dict of :func:`reproduction_metrics` (lengths in L; ``correspondence`` only with an
    original)."""

    u: float
    ubar: float
    normalized: float
    path_length: int
    rms: float | None
    max: float | None
    n_pairs: int | None
    correspondence: str
    n_reference: int
    n_reproduction: int
    estimator: str
    arc_length_ratio: float
    frame_orth_err: float


def reproduction_metrics(reference_sig: Signature, reproduction: Trajectory,
                         original: Trajectory | None = None, *, estimator: str | None = None,
                         options: DescribeOptions | None = None, variant: Variant | None = None,
                         step: str = "symmetric2", window: int | float | None = None,
                         open_ends: bool = False, align_scale: bool = False) -> Metrics:
    """Quality of a reproduction against its reference signature (and original trajectory).

    A flat view of :func:`reproduce.assess.assess_reproduction` (which see for what is measured
    and how rows are paired). ``estimator`` (default: the reference's own if ``polyfit`` or
    ``joint``, else ``polyfit``) overrides the one in ``options``.

    Returns
    -------
    Metrics
        ``u``, ``ubar`` (Eq. 15), ``normalized``, ``path_length``; ``rms``, ``max`` (L),
        ``n_pairs`` and ``correspondence`` of the positions after the best rigid motion (a
        similarity with ``align_scale``) when ``original`` is given, else None;
        ``arc_length_ratio``; ``frame_orth_err`` (NaN if the column is absent);
        ``n_reference``, ``n_reproduction``, ``estimator``.

    Raises
    ------
    InputError
        As :func:`reproduce.assess.assess_reproduction`.
    """
    opts = options
    if estimator is not None:
        opts = (opts or DescribeOptions()).replace(estimator=Estimator(estimator))
    a = assess_reproduction(reference_sig, reproduction, original, variant=variant, options=opts,
                            step=step, window=window, open_ends=open_ends, align_scale=align_scale)
    out: Metrics = {"u": a.u, "ubar": a.ubar, "normalized": a.normalized, "path_length": a.path_length,
                    "rms": None, "max": None, "n_pairs": None, "n_reference": a.n_reference,
                    "n_reproduction": a.n_reproduction, "estimator": a.estimator}
    if a.aligned is not None:
        out.update(rms=a.aligned.rms, max=a.aligned.max, n_pairs=a.aligned.n_pairs,
                   correspondence=a.aligned.correspondence)
    out["arc_length_ratio"] = a.arc_length_ratio
    out["frame_orth_err"] = float("nan") if a.frame_orth_err is None else a.frame_orth_err
    return out
