"""k-NN DTW search: exact against brute force, valid lower bounds, pruning, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import SHARED_DATA
from trajsig.signature.errors import InputError
from trajsig.signature.matching.dtw import dtw_distance
from trajsig.signature.matching.dtw_search import build_templates, knn, lower_bounds, nearest


def _set(seed: int, n: int, c_n: int = 3, nan_p: float = 0.0, lens=(5, 30)):
    rng = np.random.default_rng(seed)
    seqs = []
    for _ in range(n):
        m = int(rng.integers(*lens))
        x = np.cumsum(rng.normal(size=(m, c_n)), axis=0) / np.sqrt(m)
        if nan_p:
            mask = rng.random(x.shape) < nan_p
            mask[:, 0] = False
            x[mask] = np.nan
        seqs.append(x)
    return seqs, rng


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["symmetric1", "symmetric2"]),
       st.sampled_from(["l2", "l1", "sqeuclidean"]), st.sampled_from([None, 0, 2, 5]),
       st.sampled_from([0.0, 0.25]), st.sampled_from(["ubar", "u"]), st.integers(1, 4),
       st.sampled_from(["auto", "envelope", "endpoints", "none"]))
def test_knn_is_exact_and_bounds_are_valid(seed, step, metric, window, nan_p, rank_by, k, bounds):
    seqs, rng = _set(seed, 25, nan_p=nan_p)
    templates = build_templates(seqs, labels=[f"c{i % 4}" for i in range(25)])
    q = seqs[int(rng.integers(25))][::2] + rng.normal(scale=0.1, size=(1, 3))
    us = np.array([dtw_distance(q, s, step=step, window=window, metric=metric) for s in seqs])
    lb = lower_bounds(q, templates, step=step, window=window, metric=metric)
    assert np.all(lb <= us * (1 + 1e-12) + 1e-12)
    lens = np.array([len(s) for s in seqs])
    dist = 2 * us / (len(q) + lens) if rank_by == "ubar" else us
    want = np.argsort(dist, kind="stable")[:k]
    res = knn(q, templates, k, step=step, window=window, metric=metric, rank_by=rank_by,
              bounds=bounds)
    np.testing.assert_allclose(res.distances, dist[want], rtol=1e-12)
    np.testing.assert_array_equal(res.indices, want)
    np.testing.assert_allclose(res.u, us[want], rtol=1e-12)
    assert res.labels == tuple(f"c{i % 4}" for i in want)
    assert res.n_lb_pruned + res.n_abandoned + res.n_full == 25


def test_pruning_does_work_on_clustered_templates():
    seqs, rng = _set(1, 400, c_n=4, lens=(60, 100))
    templates = build_templates(seqs)
    q = seqs[123] + rng.normal(scale=0.02, size=seqs[123].shape)
    res = knn(q, templates, 1, window=8, bounds="envelope")
    assert res.indices[0] == 123
    assert res.n_lb_pruned > 300 and res.n_full < 40  # most DTW work is skipped
    idx, d = nearest(q, templates, window=8)
    assert idx == 123 and d == pytest.approx(res.distances[0])
    brute = knn(q, templates, 1, window=8, bounds="none")
    assert brute.indices[0] == 123 and brute.distances[0] == pytest.approx(res.distances[0])


def test_default_bounds_use_the_envelope_on_a_ten_percent_band():
    """bounds="auto" takes the envelope bound once a band has more than ENVELOPE_WORTH cells per
    bound operation (here (2·8+1)·~80 cells per ~160·4: about 2), so the default search skips most
    DTW runs as the explicit envelope does."""
    seqs, rng = _set(1, 400, c_n=4, lens=(60, 100))
    templates = build_templates(seqs)
    q = seqs[123] + rng.normal(scale=0.02, size=seqs[123].shape)
    auto = knn(q, templates, 1, window=8)
    env = knn(q, templates, 1, window=8, bounds="envelope")
    assert auto.indices[0] == env.indices[0] == 123 and auto.distances[0] == env.distances[0]
    assert auto.n_lb_pruned == env.n_lb_pruned > 300


def test_errors():
    seqs, _ = _set(0, 5)
    templates = build_templates(seqs)
    with pytest.raises(InputError, match="channels"):
        knn(np.zeros((5, 2)), templates)
    with pytest.raises(InputError, match="k must"):
        knn(seqs[0], templates, 6)
    with pytest.raises(InputError, match="bounds"):
        knn(seqs[0], templates, bounds="LB_Improved")
    with pytest.raises(InputError, match="rank_by"):
        knn(seqs[0], templates, rank_by="median")
    with pytest.raises(InputError, match="no templates"):
        build_templates([])
    with pytest.raises(InputError, match="channels"):
        build_templates([np.zeros((4, 3)), np.zeros((4, 2))])
    with pytest.raises(InputError, match="labels"):
        build_templates(seqs, labels=["a"])
    assert not templates.data.flags.writeable


DATA = SHARED_DATA
MSR = DATA / "trajectories" / "msr_action3d_real3d"


@pytest.mark.skipif(not MSR.is_dir(), reason="shared real data not present")
def test_real_kinect_hands_search_matches_brute_force():
    """MSR Action3D right hand (joint 12), actions 1–6, subjects 1–3, repetitions 1–2, centred
    positions: the pruned search returns the brute-force neighbours, and leave-one-out 1-NN is
    well above chance (1/6; measured 22/36 = 0.61)."""
    seqs, labels = [], []
    for f in sorted(MSR.glob("a0[1-6]_s0[1-3]_e0[12]_skeleton3D.txt")):
        x = np.loadtxt(f).reshape(-1, 20, 4)[:, 11, :3]
        if not np.any(x):
            continue
        seqs.append(x - x.mean(axis=0))
        labels.append(f.name[:3])
    assert len(seqs) >= 30
    hits = 0
    for i, q in enumerate(seqs):
        rest = [s for j, s in enumerate(seqs) if j != i]
        rest_labels = [lab for j, lab in enumerate(labels) if j != i]
        ts = build_templates(rest, rest_labels)
        res = knn(q, ts, 3, bounds="envelope")
        ub = np.array([2 * dtw_distance(q, s) / (len(q) + len(s)) for s in rest])
        np.testing.assert_allclose(res.distances, np.sort(ub)[:3], rtol=1e-12)
        hits += res.labels[0] == labels[i]
    assert hits / len(seqs) > 2 / 6


@pytest.mark.parametrize("nan_p", [0.0, 0.25])
def test_cached_envelope_bounds_equal_the_per_template_bounds(nan_p):
    """The envelopes kept on a TemplateSet give bit-identical bounds to the per-template
    computation (so the search order, and with it every result, is unchanged)."""
    from trajsig.signature.matching.dtw_search import _bounds_for, _endpoint_bounds, _lower_bounds

    for seed in range(4):
        seqs, rng = _set(seed, 30, c_n=1 + seed % 4, nan_p=nan_p if seed % 4 else 0.0, lens=(2, 25))
        templates = build_templates(seqs)
        for q in (seqs[3][::2] + 0.1, seqs[5], np.cumsum(rng.normal(size=(17, seqs[0].shape[1])), 0)):
            for r in (-1.0, 0.0, 2.0, 5.0):
                for sym2 in (True, False):
                    for metric in (0, 1, 2):
                        w = rng.uniform(0.2, 2.0, size=q.shape[1])
                        want = np.maximum(
                            _lower_bounds(q, templates.buffer, templates.offsets, w, metric, sym2, r),
                            _endpoint_bounds(q, templates.buffer, templates.offsets, w, metric, sym2))
                        got, used = _bounds_for(q, templates, w, metric, sym2, r, "envelope")
                        assert used
                        np.testing.assert_array_equal(got, want)
        assert 0 < len(templates._envelopes) <= 4  # kept per query length, bounded
