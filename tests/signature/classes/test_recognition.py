"""Recognition invariant to translation and rotations (issue 14): motion features, rotation-aligned
DTW and its exact search, the classifier, the model file and the CLI."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import REPO_ROOT, SHARED_DATA
from scipy.spatial.transform import Rotation
from trajsig.signature.classes.motion_classifier import MotionClassifier, Recording
from trajsig.signature.errors import InputError
from trajsig.signature.matching.dtw import dtw_distance
from trajsig.signature.matching.motion_features import (
    FeatureSpec,
    gravity_frame,
    motion_channels,
    parse_up,
    smooth_positions,
)
from trajsig.signature.matching.rotation_dtw import (
    aligned_distance,
    aligned_nearest,
    bound_profile,
    bound_weights,
    build_aligned_templates,
)

_ROOT = REPO_ROOT
_DATA = [p for p in (SHARED_DATA, _ROOT.parents[1] / "shared" / "data") if p.is_dir()]
MSR = (_DATA[0] if _DATA else _ROOT) / "trajectories" / "msr_action3d_real3d"
UP = (0.0, 1.0, 0.0)


def shape(kind: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Four classes of 3-D hand paths (+y up), with random size, timing and noise."""
    s = np.linspace(0.0, 1.0, n) ** rng.uniform(0.8, 1.25)
    a = 2 * np.pi * s
    paths = [
        np.column_stack([np.cos(a), np.sin(a), 0.3 * s]),             # circle in a vertical plane
        np.column_stack([np.cos(a), 0.2 * s, np.sin(a)]),             # circle in the horizontal plane
        np.column_stack([np.sin(2 * a), np.sin(a), 0.0 * s]),         # figure of eight, vertical
        np.column_stack([s, np.abs(np.sin(2 * a)), 0.2 * np.cos(a)]),  # bounces along a line
    ]
    x = paths[kind] * rng.uniform(0.8, 1.2) + rng.normal(scale=0.02, size=(n, 3))
    return x + rng.normal(size=3)


def dataset(n_per: int, seed: int) -> tuple[list[Recording], list[str]]:
    rng = np.random.default_rng(seed)
    recs, labels = [], []
    for k in range(4):
        for _ in range(n_per):
            n = int(rng.integers(30, 50))
            recs.append(Recording(np.arange(n) / 15.0, shape(k, n, rng), UP))
            labels.append(f"c{k}")
    return recs, labels


def yaw(theta: float) -> np.ndarray:
    return Rotation.from_rotvec(theta * np.array(UP)).as_matrix()


def test_gravity_frame_and_up_parsing() -> None:
    for up in ([0, 1, 0], [0, -1, 0], [0, 0, -1], [1, 2, 3]):
        r = gravity_frame(np.asarray(up, float))
        np.testing.assert_allclose(r @ parse_up(up), [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(parse_up("0, 2, 0"), [0, 1, 0])
    with pytest.raises(InputError):
        parse_up("0 0 0")
    with pytest.raises(InputError):
        parse_up("up")


def test_vector_smoothing_is_rotation_equivariant() -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(60, 3)), axis=0)
    r = Rotation.random(random_state=4).as_matrix()
    np.testing.assert_allclose(smooth_positions(x @ r.T, 2.0), smooth_positions(x, 2.0) @ r.T, atol=1e-10)


@settings(max_examples=15, deadline=None)
@given(st.floats(0.0, 2 * np.pi), st.integers(0, 10_000))
def test_aligned_distance_invariant_and_bounded(theta: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    spec = FeatureSpec("position+invariant", "yaw", n_points=30)
    a = motion_channels(np.arange(40) / 15, shape(0, 40, rng), UP, spec)
    b = motion_channels(np.arange(35) / 15, shape(int(rng.integers(4)), 35, rng), UP, spec)
    w = spec.weights()
    d = aligned_distance(a, b, "yaw", window=5, weights=w)
    a_rot = a.copy()
    a_rot[:, :3] = a[:, :3] @ Rotation.from_rotvec([0, 0, theta]).as_matrix().T   # about the gravity-frame z
    assert aligned_distance(a_rot, b, "yaw", window=5, weights=w) == pytest.approx(d, rel=1e-9, abs=1e-12)
    # the bound-profile DTW is a lower bound
    lb = dtw_distance(bound_profile(a, "yaw"), bound_profile(b, "yaw"), window=5,
                      weights=bound_weights(w, "yaw"))
    assert lb <= d * (1 + 1e-12)
    r3 = Rotation.random(random_state=seed).as_matrix()
    a3 = a.copy()
    a3[:, :3] = a[:, :3] @ r3.T
    sp = FeatureSpec("position", "rotation", n_points=30)
    full = aligned_distance(a[:, :3], b[:, :3], "rotation", window=5)
    assert aligned_distance(a3[:, :3], b[:, :3], "rotation", window=5) == pytest.approx(full, rel=1e-7)
    assert sp.n_rotated == 3


def test_aligned_search_is_exact() -> None:
    recs, labels = dataset(4, seed=1)
    spec = FeatureSpec("position", "rotation", n_points=25)
    feats = [motion_channels(r.t, r.xyz, r.up, spec) for r in recs]
    ts = build_aligned_templates(feats[1:], labels[1:], "rotation")
    other = motion_channels(np.arange(40) / 15, shape(2, 40, np.random.default_rng(9)), UP, spec)
    for q in (feats[0], other):
        m = aligned_nearest(q, ts, window=3)
        brute = [aligned_distance(q, f, "rotation", window=3) / (0.5 * (len(q) + len(f)))
                 for f in feats[1:]]
        assert m.index == int(np.argmin(brute))
        assert m.distance == pytest.approx(min(brute), rel=1e-12)
        assert m.n_aligned < len(brute)           # the bounds did prune


@pytest.mark.parametrize("invariance", ["yaw", "rotation"])
@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_rotated_test_set_gives_the_same_predictions(invariance: str, seed: int) -> None:
    recs, labels = dataset(3, seed=0)
    clf = MotionClassifier.fit(recs, labels, spec=FeatureSpec("position+invariant", invariance, 24))
    queries, qlab = dataset(2, seed=100)
    rng = np.random.default_rng(seed)
    before = [clf.classify(q).label for q in queries]
    assert np.mean([p == y for p, y in zip(before, qlab, strict=True)]) >= 0.75
    for q, b in zip(queries, before, strict=True):
        r = (yaw(rng.uniform(0, 2 * np.pi)) if invariance == "yaw"
             else Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix())
        moved = replace(q, xyz=q.xyz @ r.T + rng.normal(size=3))
        assert clf.classify(moved).label == b


def test_no_invariance_sees_the_rotation() -> None:
    """Control: without invariance a turned camera changes the predictions (the test can fail)."""
    recs, labels = dataset(3, seed=0)
    clf = MotionClassifier.fit(recs, labels, spec=FeatureSpec("position", "none", 24))
    queries, _ = dataset(2, seed=100)
    changed = sum(clf.classify(q).label != clf.classify(replace(q, xyz=q.xyz @ yaw(2.0).T)).label
                  for q in queries)
    assert changed >= 2


@pytest.mark.skipif(not MSR.is_dir(), reason="shared real data not present")
def test_real_msr_yaw_invariant_accuracy(tmp_path: Path) -> None:
    """MSR s01–s03 → s04–s06 (every 3rd query), each query turned about the vertical: yaw-aligned
    DTW keeps ≈ 55 % (measured 56–57 % on all queries); unaligned positions fall to ≈ 27 %."""
    from trajsig.signature.trajectory_io import load_trajectory

    from trajsig.importers import import_dataset

    rep = import_dataset("msr", MSR, tmp_path)
    recs = [Recording(*(lambda t: (t.t, t.xyz))(load_trajectory(e.resolve())), UP) for e in rep.entries]
    tr = [i for i, e in enumerate(rep.entries) if e.subject in ("s01", "s02", "s03")]
    te = [i for i, e in enumerate(rep.entries) if e.subject not in ("s01", "s02", "s03")][::3]
    labels = [e.label for e in rep.entries]
    clf = MotionClassifier.fit([recs[i] for i in tr], [labels[i] for i in tr],
                               spec=FeatureSpec("position", "yaw", 32))
    rng = np.random.default_rng(0)
    ok = [clf.classify(replace(recs[i], xyz=recs[i].xyz @ yaw(rng.uniform(0, 6.3)).T)).label == labels[i]
          for i in te]
    assert np.mean(ok) >= 0.45


def _write_manifest(tmp: Path, recs: list[Recording], labels: list[str], name: str, up: bool) -> Path:
    from trajsig.signature.trajectory import Trajectory
    from trajsig.signature.trajectory_io import save_trajectory

    rows = []
    for i, (r, lab) in enumerate(zip(recs, labels, strict=True)):
        p = tmp / f"{name}{i}.csv"
        save_trajectory(Trajectory(r.t, r.xyz), p)
        rows.append([p.name, lab, "s1", "0 1 0"] if up else [p.name, lab, "s1"])
    m = tmp / f"{name}.csv"
    with m.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["path", "label", "subject", "up"] if up else ["path", "label", "subject"])
        w.writerows(rows)
    return m


def test_cli_learn_classify_follow_invariance(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from trajsig.signature.classes import load_models

    from trajsig.cli import main

    recs, labels = dataset(3, seed=0)
    train = _write_manifest(tmp_path, recs, labels, "train", up=True)
    queries, qlab = dataset(2, seed=100)
    rng = np.random.default_rng(5)
    moved = [replace(q, xyz=q.xyz @ yaw(rng.uniform(0, 6.3)).T) for q in queries]
    test = _write_manifest(tmp_path, moved, qlab, "test", up=False)
    assert main(["learn", "--manifest", str(train), "-o", str(tmp_path / "m.npz")]) == 0
    models = load_models(tmp_path / "m.npz")
    assert models.recognition["features"]["invariance"] == "yaw"
    assert len(models.motion_templates) == len(recs)
    assert main(["classify", "--model", str(tmp_path / "m.npz"), "--manifest", str(test),
                 "-o", str(tmp_path / "p.csv")]) == 0
    with (tmp_path / "p.csv").open() as f:
        pred = [r["predicted"] for r in csv.DictReader(f)]
    assert np.mean([p == y for p, y in zip(pred, qlab, strict=True)]) >= 0.75
    assert main(["learn", "--manifest", str(train), "-o", str(tmp_path / "n.npz"),
                 "--invariance", "none", "--up", "0,0,0"]) != 0
    assert "error" in capsys.readouterr().err
