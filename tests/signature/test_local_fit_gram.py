"""Gram matrices of non-uniform fit columns from the basis derivative rows and from the fit
pass's moments (signature/estimation/local_fit_gram.py) against those of the weights themselves."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import (
    local_fit,
    local_fit_cross,
    local_fit_gram,
    local_fit_kernels,
    local_fit_lanes,
)
from trajsig.signature.estimation.linear_weights import column_weights
from trajsig.signature.estimation.local_fit_gram import gram_at, weights_gram
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.estimation.weight_store import shared_weights

from tests.signature.test_weight_store import _jittered

SPECS = {
    "one window": [(4, 6, 1), (4, 6, 2), (4, 6, 3), (4, 6, 4), (4, 6, 3)],
    "windows and edge fits": [(9, 6, 1, 7, 4), (9, 6, 2, 6, 5), (8, 5, 3, 8, 5), (9, 6, 4, 5, 4),
                              (9, 5, 3, 8, 5)],
}


@pytest.mark.parametrize("kernels", [False, True])
@pytest.mark.parametrize("case", sorted(SPECS))
def test_gram_equals_the_weights_gram(case: str, kernels: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """At every sample (edge samples with their edge fits, windows of different half-widths) and
    at a scattered subset, outside and inside a describe scope after fit_columns, the Gram
    matrices equal ⟨W_a, W_b⟩ of column_weights to rounding."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", kernels)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    specs = SPECS[case]
    n = 160
    t, x = _jittered(n, 3)
    for at in (np.arange(n), np.array([0, 2, 5, 8, 9, 40, 41, 150, 159])):
        ref = weights_gram(column_weights(t, specs, at)[1], specs)
        scale = np.sqrt(np.einsum("aab,ccb->acb", ref, ref))  # |G_ab| <= sqrt(G_aa G_bb)
        assert np.max(np.abs(gram_at(t, specs, at) - ref) / scale) < 1e-10
        with shared_weights(t):
            fit_columns(t, x, specs)
            if kernels:  # the scope's case reads the moments the fit pass kept (not a recompute)
                for m in {s[0] for s in specs}:
                    assert local_fit._kept(t, at, m) is not None
            if case == "one window":  # every pair kept, by either path: no rows, no weights
                assert local_fit._kept(t, at, 4) is not None
                monkeypatch.setattr(local_fit_gram, "derivative_rows", None)
                monkeypatch.setattr(local_fit_gram, "column_weights", None)
            assert np.max(np.abs(gram_at(t, specs, at) - ref) / scale) < 1e-10
            monkeypatch.setattr(local_fit_gram, "derivative_rows", local_fit.derivative_rows)
            monkeypatch.setattr(local_fit_gram, "column_weights", column_weights)


CROSS_SPECS = {
    # larger windows of degree p_b + 1 and p_b against the smaller one, three half-widths
    "p_a = p_b + 1 and p_a = p_b": [(9, 6, 1), (9, 6, 2), (7, 5, 3), (9, 6, 4), (9, 5, 3)],
    "three half-widths": [(6, 6, 1), (9, 6, 2), (11, 7, 3), (8, 6, 4), (11, 7, 2)],
}


@pytest.mark.parametrize("case", sorted(CROSS_SPECS))
def test_cross_window_gram_from_the_fit_passes(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Columns on windows of different half-widths (p_a ≤ p_b + 1): inside a describe scope the
    Gram matrices come from the fit passes' cross-window moments (local_fit_cross, the
    compiled lane_gram_kernel is not called) and equal ⟨W_a, W_b⟩ of the weights to rounding,
    at every sample and at a scattered subset."""
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    specs = CROSS_SPECS[case]
    n = 300
    t, x = _jittered(n, 5)
    inner = np.arange(12, n - 12)
    for at in (inner, np.array([12, 13, 40, 41, 77, 150, 287])):
        ref = weights_gram(column_weights(t, specs, at)[1], specs)
        scale = np.sqrt(np.einsum("aab,ccb->acb", ref, ref))
        with shared_weights(t):
            fit_columns(t, x, specs)
            monkeypatch.setattr(local_fit_gram.lanes, "lane_gram_kernel", None)
            got = gram_at(t, specs, at)
            monkeypatch.setattr(local_fit_gram.lanes, "lane_gram_kernel", local_fit_lanes.lane_gram_kernel)
        assert np.max(np.abs(got - ref) / scale) < 1e-11
        cross = [(a, b) for a in range(5) for b in range(5) if specs[a][0] != specs[b][0]]
        assert cross and max(float(np.max(np.abs(ref[a, b]) / scale[a, b])) for a, b in cross) > 0.1


def test_cross_window_gram_falls_back_where_the_identity_does_not_hold(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """p_a > p_b + 1 is not kept (the lane kernel's weights' Gram serves it), and where the
    smaller window has exactly p_b + 1 distinct times (repeated timestamps) the identity is not
    used either: both give the weights' Gram matrices (NaN where those are singular)."""
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n = 200
    t, x = _jittered(n, 7)
    assert local_fit_cross.requests([(9, 8, 1), (7, 5, 3)]) == {}
    specs = [(9, 5, 1), (4, 4, 3), (9, 5, 2), (4, 4, 2)]
    t2 = t.copy()
    t2[100:105] = t2[100]  # the 9-sample windows holding all five equal times: 5 distinct times
    at = np.arange(90, 112)
    ref = weights_gram(column_weights(t2, specs, at)[1], specs)
    with shared_weights(t2):
        fit_columns(t2, x, specs)
        kept = local_fit_cross.moments_for(t2)
        assert np.any(kept.distinct(t2, at, 4) == 5)  # q^S_{p_b+1} vanishes (exact arithmetic)
        assert local_fit_cross.cross_gram(t2, at, [(9, 5, 1, 4, 4, 3)]) is None
        assert local_fit_cross.cross_gram(t2, np.arange(20, 40), [(9, 5, 1, 4, 4, 3)]) is not None
        got = gram_at(t2, specs, at)
    ok = np.isfinite(ref)
    assert np.array_equal(ok, np.isfinite(got))
    scale = np.sqrt(np.abs(np.einsum("aab,ccb->acb", ref, ref)))
    assert np.max(np.abs(got - ref)[ok] / scale[ok]) < 1e-9
