"""The per-sample inputs of the τ smoothing (:mod:`signature.estimation.tau_smoothing`) and of
its bias term (:mod:`signature.estimation.tau_smoothing_bias`): which samples carry weight, and
their relative precisions w = (s₀/se)², w·value and w·noise se (the noise se √(se² − b²), b the
sample's own bias estimate). One definition for both, so the bias term always sees the weights
the smoothing uses."""

from __future__ import annotations

import numpy as np


def usable(values: np.ndarray, se: np.ndarray, lo: int, hi: int, edge: int) -> np.ndarray:
    """(hi − lo,) samples lo..hi−1 that carry weight: finite value, finite positive se, outside
    the first and last ``edge`` samples."""
    s = se[lo:hi]
    ok = np.isfinite(values[lo:hi]) & (s > 0) & (s < np.inf)
    n = values.shape[0]
    ok[:max(0, edge - lo)] = False
    ok[max(0, n - edge - lo):] = False
    return ok


def block_inputs(values: np.ndarray, se: np.ndarray, bias: np.ndarray, lo: int, hi: int, edge: int,
                  se_min: float) -> tuple[np.ndarray, ...]:
    """The inputs of samples lo..hi−1 (zero outside the data and where not usable): w =
    (se_min/se)², w·value, w·noise se, and (usable, bias b, noise se √(se² − b²)) of them."""
    n = values.shape[0]
    a, b = max(lo, 0), min(hi, n)
    use = usable(values, se, a, b, edge)
    s = se[a:b]
    bb = np.minimum(bias[a:b], s)
    bb = np.where(use & (bb >= 0.0), bb, 0.0)  # a NaN bias counts as 0
    with np.errstate(divide="ignore", invalid="ignore"):
        noise = np.where(use, np.sqrt(np.maximum(s * s - bb * bb, 0.0)), 0.0)
        w = np.where(use, (se_min / s) ** 2, 0.0)  # relative precisions, in (0, 1]
    wv = w * np.where(use, values[a:b], 0.0)
    wn = w * noise
    if a > lo or b < hi:  # zero padding beyond the data
        w, wv, wn = (np.concatenate([np.zeros(a - lo), z, np.zeros(hi - b)]) for z in (w, wv, wn))
    return w, wv, wn, use, bb, noise
