"""The compiled edge-rule kernel (signature/estimation/edge_kernel.py) against its numpy
reference (window_choice.edge_sq_reference), and the window choice it feeds."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation.noise import extent


def _setup(n: int, seed: int):
    c = curves.helix(n=n)
    x = c.xyz + np.random.default_rng(seed).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    x = x - x[0]
    cands = W._candidates(n, (4, 5, 6, 7, 8), None)
    kmax = min(40, max(3, (n - 1) // 4))
    use = tuple(cc for cc in cands
                if max(2 * max(cc[0] + 2, cc[1] + 2) + 1, kmax + max(cc[0] + 2, cc[1] + 2)) <= n)
    return np.concatenate([x, x[::-1]], axis=1), W._edge_tables(use, kmax), kmax


@pytest.mark.parametrize(("n", "seed"), [(30, 0), (61, 1), (200, 2)])
def test_kernel_matches_numpy_reference(n: int, seed: int) -> None:
    ends, tab, kmax = _setup(n, seed)
    got = W.edge_sq_table(ends, tab, kmax)
    ref = W.edge_sq_reference(ends, tab, kmax)
    assert got.shape == ref.shape == (tab["m"].size, 5, kmax)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    fin = np.isfinite(ref)
    # summation order differs: agreement to rounding of the largest term per order
    scale = np.nanmax(np.abs(ref), axis=(0, 2), keepdims=True)
    assert np.all(np.abs(got - ref)[fin] <= (1e-10 * np.broadcast_to(scale, ref.shape))[fin])


def test_edge_choice_same_as_reference(monkeypatch) -> None:
    """The chosen edge windows do not change when the numpy reference computes the table."""
    c = curves.helix(n=200)
    x = c.xyz + np.random.default_rng(4).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    fast = W.choose_windows(c.t, x)
    monkeypatch.setattr(W, "edge_sq_table", W.edge_sq_reference)
    slow = W.choose_windows(c.t, x)
    assert fast == slow
