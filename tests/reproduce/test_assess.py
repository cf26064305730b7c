"""The one reproduction assessor (reproduce.assess): the pipeline's report figures and the
metrics dict are two layouts of the same measurement, checked on analytic curves."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.reproduce import Variant, assess_reproduction, reproduce
from trajsig.reproduce.metrics import reproduction_metrics
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.describe import describe

from trajsig.pipeline.assess import compare_stage


@pytest.fixture(scope="module")
def helix():
    c = curves.conical_helix(n=160)
    return c, describe(c.trajectory)


@pytest.mark.parametrize("variant", [Variant(), Variant(reverse=True), Variant(skip_first=9, skip_last=5),
                                     Variant(scale=1.7, start=(1.0, 2.0, 3.0)), Variant(resample_step=0.5)])
def test_pipeline_and_metrics_report_the_same_measurement(helix, variant):
    c, sig = helix
    rep = reproduce(sig, variant)
    figs, _rep_sig, path = compare_stage(c.trajectory, sig, rep, variant)
    m = reproduction_metrics(sig, rep, c.trajectory, variant=variant, align_scale=variant.scales_geometry)
    assert figs["ubar"] == m["ubar"] and figs["u"] == m["u"] and figs["path_length"] == m["path_length"]
    assert figs["aligned_rms"] == m["rms"] and figs["aligned_max"] == m["max"]
    assert figs["pairs"] == m["n_pairs"] == len(variant.expected_order(len(sig)))
    assert figs["aligned_rms"] < 1e-3 * c.length          # an exact reproduction of a clean curve
    if variant.scales_geometry:
        assert figs["align_scale"] == pytest.approx(1 / 1.7, rel=1e-3)
    assert ("rms" in figs) == variant.preserves_pose
    # the DTW path is given in samples of the *reference* signature, in the order visited
    assert path.shape[1] == 2 and set(path[:, 0]) <= set(variant.expected_order(len(sig)).tolist())


def test_resampled_rows_are_paired_only_where_they_reproduce_a_sample_exactly(helix):
    """Linear and Hermite re-interpolation of an exact reproduction both retrace the curve at the
    signature samples; the rows in between are not charged with a reference chord error."""
    c, sig = helix
    lin = assess_reproduction(sig, reproduce(sig, Variant(resample_step=0.5)), c.trajectory)
    herm = assess_reproduction(sig, reproduce(sig, Variant(resample_step=0.5, resample_method="hermite")),
                               c.trajectory)
    base = assess_reproduction(sig, reproduce(sig), c.trajectory)
    for a in (lin, herm):
        assert a.aligned.correspondence == "resampled index" and a.aligned.n_pairs == len(sig)
        assert a.aligned.rms == pytest.approx(base.aligned.rms, rel=1e-6)
    assert base.aligned.correspondence == "index" and base.aligned.rms < 1e-4 * c.length
    assert herm.ubar < 0.2 * lin.ubar                      # the channels do see the interpolant


def test_reversal_is_read_from_the_sig_index_column_without_a_variant(helix):
    c, sig = helix
    rev = reproduce(sig, Variant(reverse=True))
    a = assess_reproduction(sig, rev, c.trajectory)
    b = assess_reproduction(sig, rev, c.trajectory, variant=Variant(reverse=True))
    assert a.ubar == b.ubar and a.aligned.rms == b.aligned.rms < 1e-3 * c.length
    assert np.array_equal(a.path, b.path)


def test_without_sig_index_rows_pair_by_index_and_lengths_are_ratioed(helix):
    c, sig = helix
    rep = reproduce(sig)
    plain = type(rep)(rep.t, rep.xyz)
    a = assess_reproduction(sig, plain, c.trajectory)
    assert a.aligned.correspondence == "index" and a.frame_orth_err is None
    assert a.arc_length_ratio == pytest.approx(1.0, abs=1e-3)


def test_too_few_samples_is_an_input_error(helix):
    _, sig = helix
    rep = reproduce(sig)
    with pytest.raises(InputError, match="at least 7"):
        assess_reproduction(sig, rep.slice(0, 5))
    figs, rep_sig, path = compare_stage(rep, sig, rep.slice(0, 5), Variant())
    assert "error" in figs and rep_sig is None and path is None
