"""The Gram matrices ⟨W_a, W_b⟩ of the fit columns' linear weights, and the delta method at
chosen samples (:func:`invariant_var_at`): the building blocks of
:mod:`signature.estimation.uncertainty`.

Units: entry (a, b) of a Gram matrix is in 1/s^(j_a + j_b) (j the derivative orders).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.delta_method import delta_var, same_views
from trajsig.signature.estimation.local_fit_gram import gram_at
from trajsig.signature.estimation.polyfit import Spec, span, uniform_column_weights

_BLOCK = 8192
"""Samples per block of the non-uniform weights (memory ∝ block × columns × window)."""


@lru_cache(maxsize=256)
def unit_gram(specs: tuple[Spec, ...]) -> np.ndarray:
    """(K, K, 2R+1) Gram matrices ⟨W_a, W_b⟩ of the column weights at Δt = 1 s for every uniform
    trajectory of more than 2R+1 samples (R = :func:`span`), the samples last: those of the first
    R samples, one interior sample and the last R (the order of
    :func:`~signature.estimation.polyfit.uniform_table`). Entry (a, b) scales as Δt^−(j_a + j_b).
    Cached; read-only."""
    big = span(specs)
    n0 = 2 * big + 2
    rows = np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)])
    w = uniform_column_weights(specs, n0, 1.0, rows)
    gram = np.ascontiguousarray(np.einsum("bkl,bql->kqb", w, w))
    gram.setflags(write=False)
    return gram


def uniform_gram(specs: Sequence[Spec], dt: float) -> np.ndarray:
    """:func:`unit_gram` for the sample spacing ``dt`` (s), (K, K, 2R+1) in 1/s^(j_a + j_b);
    cached per (specs, Δt) (the recordings of one camera share Δt). Not to be written to: it
    stays writable because numba types read-only arrays apart (the compiled delta method's
    cached signatures take these rows as they were)."""
    return _scaled_gram(tuple(tuple(map(int, s)) for s in specs), float(dt))


@lru_cache(maxsize=64)
def _scaled_gram(specs: tuple[Spec, ...], dt: float) -> np.ndarray:
    """:func:`uniform_gram` of integer spec tuples, cached."""
    j = np.array([s[2] for s in specs], dtype=np.float64)
    return unit_gram(specs) * (dt ** -(j[:, None] + j[None, :]))[:, :, None]


def invariant_var_at(t: np.ndarray, d: Sequence[np.ndarray], specs: Sequence[Spec], sigma: float,
                     at: np.ndarray, gram: np.ndarray | None) -> np.ndarray:
    """(5, b) delta-method variances at the samples ``at`` (b,)
    (:func:`~signature.estimation.uncertainty.invariant_var`);
    ``d`` the five (N, 3) derivative columns; ``gram`` the :func:`uniform_gram` rows for
    uniform times, None otherwise (then the weights' Gram matrices,
    :func:`~signature.estimation.local_fit_gram.gram_at`, by blocks)."""
    n = t.shape[0]
    out = np.empty((5, at.size))
    every = at.size == n  # all samples (at = 0..N−1): the columns by slices, not gathers
    if gram is not None:
        big = span(specs)
        if every and n > 2 * big + 1:  # the first R rows, the interior one repeated, the last R
            mid = np.broadcast_to(gram[:, :, big:big + 1], (*gram.shape[:2], n - 2 * big))
            per = np.concatenate((gram[:, :, :big], mid, gram[:, :, big + 1:]), axis=2)
        else:
            per = gram[:, :, np.where(at < big, at, np.where(at >= n - big, at - (n - big) + big + 1, big))]
        return delta_var(same_views(d, slice(None) if every else at), per, sigma, out, deduped=True)
    for s in range(0, at.size, _BLOCK):
        sel = at[s:s + _BLOCK]
        cols = same_views(d, slice(s, s + _BLOCK) if every else sel)
        delta_var(cols, gram_at(t, specs, sel), sigma, out[:, s:s + _BLOCK], deduped=True)
    return out
