"""Recognition: DTW nearest neighbour over signatures and class-model likelihood."""

from __future__ import annotations

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from scipy.spatial.transform import Rotation
from trajsig.signature import curves
from trajsig.signature.classes import fit_class_models
from trajsig.signature.classes.classify import (
    DTWClassifier,
    classify,
    classify_likelihood,
    describe_for_class,
    dtw_options,
)
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.matching.dtw import dtw
from trajsig.signature.matching.dtw_cost import FeatureScaling
from trajsig.signature.trajectory import Trajectory

DATA = SHARED_DATA / "trajectories"

SHAPES = {
    "helix": lambda n, beta: curves.helix(a=1.0, b=0.4, turns=1.2, n=n, beta=beta, grid=4001),
    "viviani": lambda n, beta: curves.viviani(n=n, beta=beta, grid=4001),
    "trefoil": lambda n, beta: curves.trefoil(n=n, beta=beta, grid=4001),
    "conical": lambda n, beta: curves.conical_helix(p0=1.0, p1=6.0, n=n, beta=beta, grid=4001),
}

_options = DescribeOptions.from_json  # the JSON form, as a model file stores it


def instance(shape: str, rng: np.random.Generator) -> Trajectory:
    """A shape under a random rigid motion, size, timing and 0.2 % position noise."""
    c = SHAPES[shape](int(rng.integers(110, 150)), float(rng.uniform(0.2, 0.6)))
    scale = float(rng.uniform(0.5, 2.0))
    xyz = c.xyz * scale
    xyz = Rotation.random(random_state=int(rng.integers(1 << 30))).apply(xyz) + rng.normal(0, 3, 3)
    xyz += rng.normal(0, 0.002 * np.ptp(xyz, axis=0).max(), xyz.shape)
    return Trajectory(c.t * rng.uniform(0.7, 1.4), xyz)


@pytest.fixture(scope="module")
def synthetic():
    rng = np.random.default_rng(0)
    train, test = [], []
    for shape in SHAPES:
        for k in range(9):
            sig = describe_for_class(instance(shape, rng))
            (train if k < 6 else test).append((shape, sig))
    s_tr = [s for _, s in train]
    models = fit_class_models(s_tr, [lab for lab, _ in train], names=[f"t{i}" for i in range(len(train))],
                              components=(1, 4), n_init=1,
                              dtw_options=dtw_options(s_tr, base=FeatureScaling(length="arc", bound=1.0)))
    return models, train, test


def test_synthetic_shapes_recognised_under_rigid_motion_scale_and_timing(synthetic) -> None:
    """Signatures are Euclidean- and (length-normalised) scale-invariant: unseen poses, sizes and
    speed profiles of four shapes are all recognised by both methods."""
    models, _, test = synthetic
    clf = DTWClassifier.from_models(models)
    for label, sig in test:
        p = clf.classify(sig)
        assert p.label == label and p.method == "dtw" and p.neighbour is not None
        q = classify_likelihood(sig, models)
        assert q.label == label
        assert q.scores[label] == max(q.scores.values())


def test_dtw_search_equals_brute_force(synthetic) -> None:
    models, _, test = synthetic
    clf = DTWClassifier.from_models(models, window=1.0)        # full window
    for _, sig in test[::3]:
        q = clf.features(sig)
        brute = [dtw(q, clf.templates.template(k), return_path=False).ubar for k in range(len(clf.templates))]
        p = clf.classify(sig)
        assert p.score == pytest.approx(min(brute), rel=1e-12)
        assert p.neighbour == clf.names[int(np.argmin(brute))]


def test_knn_vote_and_method_dispatch(synthetic) -> None:
    models, _, test = synthetic
    clf5 = DTWClassifier.from_models(models, k=5)
    label, sig = test[0]
    p = clf5.classify(sig)
    assert p.label == label and len(p.scores) >= 1
    assert classify(sig, models, "likelihood").label == label
    with pytest.raises(InputError, match="method"):
        classify(sig, models, "svm")


def test_no_templates_is_an_error(synthetic) -> None:
    _, train, _ = synthetic
    bare = fit_class_models([s for _, s in train[:6]], ["a"] * 6, keep_templates=False, components=(1, 1))
    with pytest.raises(InputError, match="no DTW templates"):
        DTWClassifier.from_models(bare)


def test_describe_for_class_shortens_a_long_window() -> None:
    rng = np.random.default_rng(1)
    tr = instance("helix", rng).slice(0, 21)
    sig = describe_for_class(tr, _options({"window": 31, "degree": 4}))
    assert len(sig) == 21 and max(sig.params["half_widths"]) == 10
    with pytest.raises(InputError, match="unknown describe option"):
        describe_for_class(tr, _options({"smoothing": 3}))


@pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data not present")
def test_real_auslan_within_signer() -> None:
    """Six signs of one signer (john): sessions 2–4 train, 1 and 5 test. Measured 78 % (DTW) and
    83 % (likelihood), chance 17 %."""
    from trajsig.importers import iter_auslan, read_auslan_sign

    root = DATA / "auslan_powerglove"
    signs = {"God", "alive", "answer", "boy", "cold", "deaf"}
    train, test = [], []
    for sess in ("john1", "john2", "john3", "john4", "john5"):
        for f, label, _, _ in iter_auslan(root / sess):
            if label in signs:
                sig = describe_for_class(read_auslan_sign(f), _options({"window": 31, "degree": 4}))
                (train if sess in ("john2", "john3", "john4") else test).append((label, sig))
    s_tr = [s for _, s in train]
    models = fit_class_models(s_tr, [lab for lab, _ in train], components=(1, 6), n_init=1,
                              dtw_options=dtw_options(s_tr, base=FeatureScaling(length="arc", bound=1.0)))
    clf = DTWClassifier.from_models(models)
    acc_dtw = np.mean([clf.classify(s).label == lab for lab, s in test])
    acc_lik = np.mean([classify_likelihood(s, models).label == lab for lab, s in test])
    assert len(test) == 18
    assert acc_dtw >= 0.6 and acc_lik >= 0.6


def _conical(beta: float) -> Trajectory:
    c = curves.conical_helix(p0=1.0, p1=6.0, n=120, beta=beta, grid=4001)
    return Trajectory(c.t, c.xyz)


def test_arc_resample_removes_timing_under_a_narrow_band() -> None:
    """A conical helix (curvature varies along it) at uniform speed vs a strongly non-uniform
    speed profile: in a 2 % band the time-sampled features cannot align (ū measured 2.26), the
    arc-length-resampled ones nearly coincide (0.028), below even the full-window time-sampled
    ū (0.095)."""
    sa, sb = describe_for_class(_conical(0.0)), describe_for_class(_conical(0.9))
    sc = FeatureScaling(length="arc", weights=(1.0, 0.0, 1.0, 0.0))

    def score(arc: bool, window: float) -> float:
        clf = DTWClassifier.from_signatures([sa], ["c"], scaling=sc, window=window, arc_resample=arc)
        return clf.classify(sb).score

    assert score(False, 0.02) > 1.0
    assert score(True, 0.02) < 0.05
    assert score(True, 0.02) < 0.5 * score(False, 1.0)


def test_channel_weights_select_channels(synthetic) -> None:
    """Weights (1, 0, 0, 0) match on κ alone: the search equals brute-force DTW on column 0."""
    _, train, test = synthetic
    sigs = [s for _, s in train]
    opts = dtw_options(sigs, window=1.0, base=FeatureScaling(length="arc", bound=1.0, weights=(1, 0, 0, 0)))
    assert opts["scaling"]["weights"] == [1.0, 0.0, 0.0, 0.0] and opts["arc_resample"] is False
    clf = DTWClassifier.from_signatures(sigs, [lab for lab, _ in train],
                                        scaling=FeatureScaling.from_dict(opts["scaling"]), window=1.0)
    for _, sig in test[::4]:
        q = clf.features(sig)
        brute = [dtw(q[:, :1], clf.templates.template(k)[:, :1], return_path=False).ubar
                 for k in range(len(clf.templates))]
        assert clf.classify(sig).score == pytest.approx(min(brute), rel=1e-12)


def test_arc_resample_option_survives_the_model_file(synthetic, tmp_path) -> None:
    from trajsig.signature.classes import load_models, save_models

    _, train, test = synthetic
    sigs = [s for _, s in train]
    opts = dtw_options(sigs, arc_resample=True, base=FeatureScaling(length="arc", bound=1.0))
    m = fit_class_models(sigs, [lab for lab, _ in train], components=(1, 1), n_init=1, dtw_options=opts)
    save_models(m, tmp_path / "m.npz")
    back = DTWClassifier.from_models(load_models(tmp_path / "m.npz"))
    here = DTWClassifier.from_models(m)
    assert back.arc_resample and here.arc_resample
    for label, sig in test[::3]:
        p, q = here.classify(sig), back.classify(sig)
        assert p.label == q.label == label and p.score == pytest.approx(q.score, rel=1e-12)


def test_describe_for_class_smoothing_option() -> None:
    from trajsig.signature.estimation.describe import describe
    from trajsig.signature.smoothing import moving_average

    rng = np.random.default_rng(2)
    tr = instance("viviani", rng)
    sig = describe_for_class(tr, _options({"smooth": [["moving-average", {"span": 5}]], "window": 15,
                                           "degree": 4}))
    ref = describe(moving_average(tr, 5), window=15, degree=4)
    np.testing.assert_array_equal(sig.kappa, ref.kappa)
    assert not np.array_equal(sig.kappa, describe_for_class(tr, _options({"window": 15, "degree": 4})).kappa)
    with pytest.raises(InputError, match="smooth"):
        describe_for_class(tr, _options({"smooth": 5}))
    with pytest.raises(InputError, match="unknown smoother"):
        describe_for_class(tr, _options({"smooth": [["median", {}]]}))


@pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data not present")
def test_real_msr_subject_independent_tuned_vs_default() -> None:
    """MSR Action3D right hand, train s01–s03 / test s04–s06 (153 queries, 20 classes, chance
    5 %). The settings chosen by cross-validation on s01–s03 (bench/signature_tuning.py: wavelet
    smoothing, window 15, κ only, bound 2, arc resampling) beat the old default (all channels,
    bound 1, no resampling, window 11) on the unseen subjects: measured 19.0 % → 23.5 %.

    The old default uses τ, so it follows the τ rule: 16.3 % under the fixed τ gate, 20.9 % with
    ``max_rel_se`` 0.5 (τ NaN on 68 % of the training samples), 19.0 % with today's default
    ``inf`` (τ NaN on 7 %, where undefined). The tuned setting matches on κ alone: 23.5 % under
    the gate and today (the margin shrank from 7.2 to 4.6 points because the old default gained)."""
    from trajsig.importers import EmptyRecordingError, iter_msr, read_msr_skeleton

    data = []
    for f, label, subject, _ in iter_msr(DATA / "msr_action3d_real3d"):
        try:
            data.append((label, subject, read_msr_skeleton(f)))
        except EmptyRecordingError:
            continue

    def accuracy(describe_opts: dict, base: FeatureScaling, arc: bool) -> float:
        sigs = [(lab, sub, describe_for_class(tr, _options(describe_opts))) for lab, sub, tr in data]
        train = [(lab, s) for lab, sub, s in sigs if sub in ("s01", "s02", "s03")]
        test = [(lab, s) for lab, sub, s in sigs if sub not in ("s01", "s02", "s03")]
        s_tr = [s for _, s in train]
        opts = dtw_options(s_tr, base=base, arc_resample=arc)
        clf = DTWClassifier.from_signatures(s_tr, [lab for lab, _ in train],
                                            scaling=FeatureScaling.from_dict(opts["scaling"]),
                                            arc_resample=arc)
        return float(np.mean([clf.classify(s).label == lab for lab, s in test]))

    old = accuracy({"window": 11, "degree": 4}, FeatureScaling(length="arc", bound=1.0), False)
    new = accuracy({"window": 15, "degree": 4, "smooth": [["wavelet", {}]]},
                   FeatureScaling(length="arc", bound=2.0, weights=(1, 0, 0, 0)), True)
    print(f"MSR signature DTW 1-NN: default {old:.3f}, tuned {new:.3f}")
    assert old == pytest.approx(0.190, abs=0.02)
    assert new == pytest.approx(0.235, abs=0.02)
    assert new > old + 0.03


def test_smoothing_never_loses_valid_samples() -> None:
    """A quantised planar trajectory (z ≡ 0; finest details all 0, threshold 0): the wavelet
    smoother keeps every sample and describe_for_class describes all 40."""
    import warnings

    from trajsig.signature.smoothing import wavelet

    t = np.arange(40) / 25.0
    u = np.linspace(0.0, 1.0, 40)
    xyz = np.column_stack([np.round(np.cos(2 * u) * 64) / 64, np.round(np.sin(2 * u) * 64) / 64,
                           np.zeros(40)])
    tr = Trajectory(t, xyz)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        raw_smoothed = wavelet(tr)
        sig = describe_for_class(tr, _options({"smooth": [["wavelet", {}]], "window": 15, "degree": 4}))
    assert raw_smoothed.n_valid == 40
    assert len(sig) == 40 and np.isfinite(sig.kappa).all()
