"""Gram matrices of non-uniform fit columns from the basis derivative rows and from the fit
pass's moments (signature/estimation/local_fit_gram.py) against those of the weights themselves."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import local_fit, local_fit_gram, local_fit_kernels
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
                if case == "one window":  # every pair kept: no basis rows computed
                    monkeypatch.setattr(local_fit_gram, "derivative_rows", None)
            assert np.max(np.abs(gram_at(t, specs, at) - ref) / scale) < 1e-10
            monkeypatch.setattr(local_fit_gram, "derivative_rows", local_fit.derivative_rows)
