"""The measured edge rule's data table (window_choice.edge_sq_table: orthonormal projections of all
windows in one product) against brute-force filters (the pseudo-inverse weights of
polyfit.uniform_weights, window by window), and the window choice it feeds."""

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


def _brute_force(ends: np.ndarray, tab: dict, kmax: int) -> np.ndarray:
    """Each candidate's edge fit and reference as explicit filters over the first samples."""
    scale = np.arange(5)[:, None, None]
    out = np.empty((tab["m"].size, 5, kmax))
    for c, (me, pe, mr) in enumerate(zip(tab["m"], tab["p"], tab["mr"], strict=True)):
        we, wr = W._edge_weights(int(me), int(pe), kmax), W._edge_weights(int(mr), int(pe) + 2, kmax)
        length = max(we.shape[2], wr.shape[2])
        dw = np.zeros((5, kmax, length))
        dw[:, :, :we.shape[2]] += we / float(me) ** scale
        dw[:, :, :wr.shape[2]] -= wr / float(mr) ** scale
        out[c] = np.sum((dw @ ends[:length]) ** 2, axis=2)
    return out


@pytest.mark.parametrize(("n", "seed"), [(30, 0), (61, 1), (200, 2)])
def test_table_matches_brute_force_filters(n: int, seed: int) -> None:
    ends, tab, kmax = _setup(n, seed)
    got = W.edge_sq_table(ends, tab, kmax)
    ref = _brute_force(ends, tab, kmax)
    assert got.shape == ref.shape == (tab["m"].size, 5, kmax)
    assert np.all(np.isfinite(ref)) and np.all(np.isfinite(got))
    # different linear algebra (QR basis vs pseudo-inverse): agreement to rounding of the
    # largest term per order
    scale = np.max(np.abs(ref), axis=(0, 2), keepdims=True)
    assert np.all(np.abs(got - ref) <= 1e-9 * scale)


def test_edge_choice_same_as_brute_force(monkeypatch) -> None:
    """The chosen edge windows do not change when the brute-force filters compute the table."""
    c = curves.helix(n=200)
    x = c.xyz + np.random.default_rng(4).normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    fast = W.choose_windows(c.t, x)
    monkeypatch.setattr(W, "edge_sq_table", _brute_force)
    slow = W.choose_windows(c.t, x)
    assert fast == slow
    assert fast.edge_half_widths != fast.half_widths  # the edge rule did choose something else
