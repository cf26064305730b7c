"""The Gram matrices ⟨W_a, W_b⟩ of the fit columns' linear weights, and the delta method at
chosen samples (:func:`invariant_se_at`): the building blocks of
:mod:`signature.estimation.uncertainty`.

Units: entry (a, b) of a Gram matrix is in 1/s^(j_a + j_b) (j the derivative orders).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.delta_method import delta_se
from trajsig.signature.estimation.linear_weights import column_weights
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
    """:func:`unit_gram` for the sample spacing ``dt`` (s), (K, K, 2R+1) in 1/s^(j_a + j_b)."""
    specs = tuple(tuple(int(v) for v in s) for s in specs)
    j = np.array([s[2] for s in specs], dtype=np.float64)
    return unit_gram(specs) * (dt ** -(j[:, None] + j[None, :]))[:, :, None]


def weights_gram(w: np.ndarray, specs: Sequence[Spec]) -> np.ndarray:
    """(K, K, b) Gram matrices ⟨W_a, W_b⟩ (the samples last) of the weights ``w`` (b, K, L) of
    the columns ``specs``: one dot product per pair of distinct columns over the transposed
    weights (a column repeated in ``specs``, e.g. r‴ for κ_s and τ, is computed once)."""
    keys = [tuple(int(v) for v in s) for s in specs]
    first = [keys.index(k) for k in keys]  # the first column of each distinct spec
    wt = np.ascontiguousarray(w.transpose(1, 2, 0))  # (K, L, b): every product on contiguous rows
    gram = np.empty((len(keys), len(keys), w.shape[0]))
    done: dict[tuple[int, int], np.ndarray] = {}
    for a in range(len(keys)):
        for b in range(a, len(keys)):
            key = (min(first[a], first[b]), max(first[a], first[b]))
            if key not in done:
                done[key] = np.einsum("lb,lb->b", wt[key[0]], wt[key[1]], out=gram[a, b])
            else:
                gram[a, b] = done[key]
            gram[b, a] = gram[a, b]
    return gram




def invariant_se_at(t: np.ndarray, d: Sequence[np.ndarray], specs: Sequence[Spec], sigma: float,
                    at: np.ndarray, gram: np.ndarray | None) -> np.ndarray:
    """(b, 5) delta-method standard errors at the samples ``at`` (b,)
    (:func:`~signature.estimation.uncertainty.invariant_se`);
    ``d`` the five (N, 3) derivative columns; ``gram`` the :func:`uniform_gram` rows for
    uniform times, None otherwise (then the weights' own Gram matrices, by blocks)."""
    n = t.shape[0]
    out = np.empty((at.size, 5))
    if gram is not None:
        big = span(specs)
        row = np.where(at < big, at, np.where(at >= n - big, at - (n - big) + big + 1, big))
        return delta_se([c[at] for c in d], gram[:, :, row], sigma, out)
    every = at.size == n  # all samples (at = 0..N−1): the columns by slices, not gathers
    for s in range(0, at.size, _BLOCK):
        sel = at[s:s + _BLOCK]
        _, w = column_weights(t, specs, sel)
        cols = [c[s:s + _BLOCK] for c in d] if every else [c[sel] for c in d]
        delta_se(cols, weights_gram(w, specs), sigma, out[s:s + _BLOCK])
    return out
