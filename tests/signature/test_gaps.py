"""Gap policy: PCHIP fill of short gaps, splitting at long ones, merging stationary samples."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.estimation.describe import describe, describe_segments
from trajsig.signature.gaps import fill_short_gaps, merge_stationary, split_segments
from trajsig.signature.trajectory import Trajectory

C = curves.helix(n=150)


def _with_nan(rows) -> Trajectory:
    xyz = np.array(C.xyz)
    xyz[rows] = np.nan
    return Trajectory(C.t, xyz)


def test_short_gap_filled_by_pchip_and_flagged() -> None:
    tr = fill_short_gaps(_with_nan(np.arange(50, 53)), max_gap=3)
    assert tr.n_valid == 150
    np.testing.assert_array_equal(np.flatnonzero(tr.columns["filled"]), [50, 51, 52])
    assert np.max(np.abs(tr.xyz[50:53] - C.xyz[50:53])) < 2e-3 * np.ptp(C.xyz[:, 0])
    sig = describe(_with_nan(np.arange(50, 53)))
    assert sig.params["n_filled"] == 3 and np.flatnonzero(sig.flags["filled"]).tolist() == [50, 51, 52]


def test_long_gap_splits_and_ends_are_trimmed() -> None:
    tr = _with_nan(np.r_[0:2, 60:70, 148:150])
    segs = split_segments(tr, max_gap=3)
    assert [(s.start, s.stop) for s in segs] == [(2, 60), (70, 148)]
    with pytest.raises(InputError, match="gap of 10"):
        describe(tr)
    sigs = describe_segments(tr)
    assert [s.params["source_start"] for s in sigs] == [2, 70] and [len(s) for s in sigs] == [58, 78]
    np.testing.assert_allclose(sigs[1].t, C.t[70:148])
    k = np.abs(sigs[1].kappa - C.kappa[70:148]).max()
    assert k < 1e-4


def test_segments_too_short_are_skipped() -> None:
    tr = _with_nan(np.r_[5:20, 25:150])
    with pytest.raises(TooShortError):
        describe_segments(tr)
    tr = _with_nan(np.r_[5:20])
    assert len(describe_segments(tr)) == 1  # the 5-sample head is skipped


def test_merge_stationary_index_map_and_dwell() -> None:
    t = np.arange(10) * 0.1
    x = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1.0001, 0, 0], [2, 0, 0], [3, 0, 0],
                  [3, 0, 0], [4, 0, 0], [5, 0, 0], [6, 0, 0]], dtype=float)
    m = merge_stationary(Trajectory(t, x), eps=0.01)
    assert m.index_map.tolist() == [0, 1, 1, 1, 2, 3, 3, 4, 5, 6]
    assert m.first.tolist() == [0, 1, 4, 5, 7, 8, 9]
    np.testing.assert_allclose(m.dwell, [0, 0.2, 0, 0.1, 0, 0, 0])
    np.testing.assert_allclose(m.traj.t, t[m.first])
    assert len(m.traj) == 7


def test_joint_estimator_survives_duplicates() -> None:
    xyz = np.insert(C.xyz, [40, 40, 90], C.xyz[[40, 40, 90]], axis=0)
    t = np.linspace(0, 6, len(xyz))
    sig = describe(Trajectory(t, xyz), "joint")
    assert sig.params["merged_samples"] == 3 and np.all(np.isfinite(sig.kappa))
    assert np.max(np.abs(sig.kappa - C.kappa[0]) / C.kappa[0]) < 1e-3
