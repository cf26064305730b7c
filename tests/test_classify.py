"""Recognition: DTW nearest neighbour over signatures and class-model likelihood."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from signature import curves
from signature.class_model import fit_class_models
from signature.classify import (
    DTWClassifier,
    classify,
    classify_likelihood,
    describe_for_class,
    dtw_options,
)
from signature.dtw import dtw
from signature.dtw_cost import ChannelScaling
from signature.errors import InputError
from signature.trajectory import Trajectory

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "trajectories"

SHAPES = {
    "helix": lambda n, beta: curves.helix(a=1.0, b=0.4, turns=1.2, n=n, beta=beta, grid=4001),
    "viviani": lambda n, beta: curves.viviani(n=n, beta=beta, grid=4001),
    "trefoil": lambda n, beta: curves.trefoil(n=n, beta=beta, grid=4001),
    "conical": lambda n, beta: curves.conical_helix(p0=1.0, p1=6.0, n=n, beta=beta, grid=4001),
}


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
                              dtw_options=dtw_options(s_tr, base=ChannelScaling(length="arc", bound=1.0)))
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
    sig = describe_for_class(tr, {"window": 31, "degree": 4})
    assert len(sig) == 21 and max(sig.params["half_widths"]) == 10
    with pytest.raises(InputError, match="unknown describe option"):
        describe_for_class(tr, {"smoothing": 3})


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
                sig = describe_for_class(read_auslan_sign(f), {"window": 31, "degree": 4})
                (train if sess in ("john2", "john3", "john4") else test).append((label, sig))
    s_tr = [s for _, s in train]
    models = fit_class_models(s_tr, [lab for lab, _ in train], components=(1, 6), n_init=1,
                              dtw_options=dtw_options(s_tr, base=ChannelScaling(length="arc", bound=1.0)))
    clf = DTWClassifier.from_models(models)
    acc_dtw = np.mean([clf.classify(s).label == lab for lab, s in test])
    acc_lik = np.mean([classify_likelihood(s, models).label == lab for lab, s in test])
    assert len(test) == 18
    assert acc_dtw >= 0.6 and acc_lik >= 0.6
