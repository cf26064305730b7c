"""The standard error of τ when τ has its own fits per sample (:class:`TauFits`).

τ = (r′×r″_τ)·r‴_τ/|r′×r″_τ|² may take its third derivative r‴_τ from one of a few candidate
fits, picked per sample, and the plane r′×r″_τ from a τ-own second-derivative fit. Its
delta-method variance (:mod:`signature.estimation.delta_method`, channel τ) then uses the Gram
matrix of the columns [r′, r″_τ, ·, ·, r‴_τ] with each sample's own specs, and its squared-bias
term (:func:`signature.estimation.bias_term.projected_bias2`) that of each sample's picked fit.

Units: variances in 1/L² (τ in 1/L).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from trajsig.signature.estimation.bias_term import bias_at, projected_bias2
from trajsig.signature.estimation.polyfit import Spec, is_uniform, span
from trajsig.signature.estimation.se_gram import invariant_se_at, uniform_gram


@dataclass(frozen=True, eq=False)
class TauFits:
    """τ's own fits, per sample.

    Attributes:
        r3_specs: the K candidate specs (m, p, 3[, m_e, p_e]) of τ's third derivative.
        pick: (N,) int, the index into ``r3_specs`` of each sample's fit (the caller's derivative
            column 4 holds that fit's r‴ at each sample, L/s³).
        plane_spec: the spec (m, p, 2[, m_e, p_e]) of τ's own second-derivative fit for its
            plane r′×r″_τ, or None (the plane of κ's r″, derivative column 1).
        plane_d2: (N, 3) that fit's r″_τ, L/s² (with ``plane_spec``), or None.
    """

    r3_specs: tuple[Spec, ...]
    pick: np.ndarray
    plane_spec: Spec | None = None
    plane_d2: np.ndarray | None = None

    def __post_init__(self) -> None:
        pick = np.asarray(self.pick)
        if pick.ndim != 1 or not np.issubdtype(pick.dtype, np.integer):
            raise ValueError("TauFits.pick must be a 1-D integer array")
        if pick.size and (pick.min() < 0 or pick.max() >= len(self.r3_specs)):
            raise ValueError(f"TauFits.pick must index the {len(self.r3_specs)} r3_specs")
        if any(int(s[2]) != 3 for s in self.r3_specs):
            raise ValueError("TauFits.r3_specs must be third-derivative specs (j = 3)")
        if (self.plane_spec is None) != (self.plane_d2 is None):
            raise ValueError("TauFits.plane_spec and plane_d2 go together")
        if self.plane_spec is not None and int(self.plane_spec[2]) != 2:
            raise ValueError("TauFits.plane_spec must be a second-derivative spec (j = 2)")
        if self.plane_d2 is not None and np.shape(self.plane_d2) != (pick.size, 3):
            raise ValueError(f"TauFits.plane_d2 must be ({pick.size}, 3)")


def tau_variance(t: np.ndarray, local: np.ndarray, derivs: Sequence[np.ndarray], specs: Sequence[Spec],
                 tau: TauFits, bias: tuple[np.ndarray, np.ndarray, float] | None, sigma: float,
                 bias_factor: float) -> np.ndarray:
    """(N,) variance of τ with its own fits per sample, every sample evaluated.

    Args:
        t: (N,) times, s; local: (3, N) positions relative to the first, L
            (:func:`~signature.estimation.bias_term.local_positions`).
        derivs: the five (N, 3) derivative columns of
            :func:`~signature.estimation.uncertainty.standard_errors`, column 4 the picked r‴_τ.
        specs: their five specs (specs[4] is not used: each sample's is ``tau.r3_specs[pick]``).
        tau: the per-sample fits.
        bias: (axis (N, 3), scale (N,), margin) of τ's squared-bias term
            (:func:`~signature.estimation.bias_term.projected_bias2`; B and |r′×r″_τ| of τ's
            plane), evaluated for every candidate and taken at the samples that picked it; None:
            no bias term.
        sigma: position-noise σ per coordinate, L.
        bias_factor: the weight of the squared-bias term.
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    pick = np.asarray(tau.pick)
    plane = (specs[1], derivs[1]) if tau.plane_spec is None else (tau.plane_spec, tau.plane_d2)
    cols = [derivs[0], plane[1], derivs[2], derivs[3], derivs[4]]
    uniform = is_uniform(t)
    var = np.zeros(n)
    groups = [np.flatnonzero(pick == k) for k in range(len(tau.r3_specs))]
    for spec3, at in zip(tau.r3_specs, groups, strict=True):
        if not at.size:
            continue
        group = [specs[0], plane[0], specs[2], specs[3], spec3]
        gram = uniform_gram(group, (t[-1] - t[0]) / (n - 1)) if uniform and n > 2 * span(group) + 1 else None
        var[at] = np.square(invariant_se_at(t, cols, group, sigma, at, gram)[:, 2])
    if bias is not None:
        axis, scale, margin = bias
        used = [k for k, at in enumerate(groups) if at.size]
        terms = [(axis, scale, tau.r3_specs[k], margin) for k in used]
        for k, (at_b, b2) in zip(used, projected_bias2(t, local, terms, sigma), strict=True):
            at = groups[k]
            var[at] += bias_factor * bias_at(at, at_b, b2, scale[at])
    return var
