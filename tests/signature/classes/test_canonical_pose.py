"""``generate`` follows the model's invariance (signature.classes.canonical_pose): models learnt
from the same recordings turned about the vertical (yaw) or by any rotation (rotation) generate
the same trajectory; an invariance-free model keeps the recorded pose."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from trajsig.reproduce.gmr import reproduce_class
from trajsig.signature import curves
from trajsig.signature.classes import fit_class_models
from trajsig.signature.classes.canonical_pose import canonical_pose, generation_pose, model_invariance
from trajsig.signature.classes.classify import describe_for_class
from trajsig.signature.errors import InputError
from trajsig.signature.trajectory import Trajectory

UP = np.array([0.0, 1.0, 0.0])


def about_up(angle: float, up: np.ndarray = UP) -> np.ndarray:
    return Rotation.from_rotvec(angle * up / np.linalg.norm(up)).as_matrix()


def random_frame(seed: int) -> np.ndarray:
    return Rotation.random(random_state=seed).as_matrix()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), angle=st.floats(-np.pi, np.pi),
       up=st.sampled_from([(0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 2.0, -0.5)]))
def test_yaw_pose_forgets_the_heading_keeps_the_tilt(seed: int, angle: float, up) -> None:
    u = np.asarray(up) / np.linalg.norm(up)
    f = random_frame(seed)
    _, c1 = canonical_pose(f, "yaw", u)
    _, c2 = canonical_pose(about_up(angle, u) @ f, "yaw", u)
    np.testing.assert_allclose(c1, c2, atol=1e-9)             # the heading is gone
    np.testing.assert_allclose(c1.T @ c1, np.eye(3), atol=1e-12)
    assert np.linalg.det(c1) == pytest.approx(1.0)
    np.testing.assert_allclose(u @ c1, u @ f, atol=1e-12)     # angles to the vertical kept
    r = c1 @ f.T                                               # a turn about up only
    np.testing.assert_allclose(r @ u, u, atol=1e-12)


def test_yaw_heading_is_plus_x_for_y_up_and_rotation_pose_is_the_identity() -> None:
    t = np.array([0.3, 0.5, -0.8])
    t /= np.linalg.norm(t)
    n = np.cross(t, [0.0, 1.0, 0.0])
    n /= np.linalg.norm(n)
    f = np.column_stack([t, n, np.cross(t, n)])
    start, c = canonical_pose(f, "yaw", UP)
    np.testing.assert_array_equal(start, np.zeros(3))
    h = c[:, 0] - (c[:, 0] @ UP) * UP                          # horizontal part of T
    np.testing.assert_allclose(h / np.linalg.norm(h), [1.0, 0.0, 0.0], atol=1e-12)
    assert c[1, 0] == pytest.approx(t[1])                       # its height kept
    start, c = canonical_pose(f, "rotation")
    np.testing.assert_array_equal(c, np.eye(3))
    with pytest.raises(InputError):
        canonical_pose(f, "none")


def test_generation_pose_follows_the_stored_invariance() -> None:
    s, f = np.array([1.0, 2.0, 3.0]), random_frame(1)
    yaw = {"features": {"features": "position", "invariance": "yaw"}, "up": [0.0, 0.0, 1.0]}
    assert model_invariance(yaw) == "yaw" and model_invariance({"features": "signature"}) == "none"
    assert generation_pose(s, f, {"features": "signature"})[0] is s     # recorded pose kept
    st_, fr = generation_pose(s, f, yaw)
    np.testing.assert_array_equal(st_, np.zeros(3))
    np.testing.assert_allclose(fr[2] , f[2], atol=1e-12)        # z up: the tilt row is kept
    assert generation_pose(s, f, yaw, "recorded")[1] is f
    np.testing.assert_array_equal(generation_pose(s, f, {}, "canonical")[1], np.eye(3))
    with pytest.raises(InputError):
        generation_pose(s, f, yaw, "sideways")


def _models(rot: np.ndarray, invariance: str):
    """Class models of one label from three helices turned by ``rot`` about the origin."""
    sigs = []
    for k, b in enumerate((0.4, 0.5, 0.6)):
        c = curves.helix(a=2.0, b=b, turns=1.2, n=120, duration=4.0)
        xyz = (c.xyz + np.array([0.5 * k, 1.0, -2.0])) @ rot.T
        sigs.append(describe_for_class(Trajectory(c.t, xyz)))
    rec = {"features": {"features": "position", "invariance": invariance}, "up": list(UP)}
    return fit_class_models(sigs, ["h"] * 3, recognition=rec, components=(1, 1), random_state=0)


@pytest.mark.parametrize("invariance", ["yaw", "rotation"])
def test_turned_training_sets_generate_the_same_trajectory(invariance: str) -> None:
    """Ground truth: the training recordings turned by R (about the vertical for yaw, a random
    3-D rotation for rotation) give the same generated trajectory; the recorded pose gives it
    turned by R (so the canonical pose is what removes the difference)."""
    rot = about_up(1.1) if invariance == "yaw" else random_frame(7)
    out = {}
    for name, r in (("ref", np.eye(3)), ("turned", rot)):
        ms = _models(r, invariance)
        m = ms.model("h")
        for pose in ("auto", "recorded"):
            start, frame = generation_pose(m.start, m.frame, ms.recognition, pose)
            import dataclasses

            out[name, pose] = reproduce_class(dataclasses.replace(m, start=start, frame=frame)).trajectory.xyz
    a, b = out["ref", "auto"], out["turned", "auto"]
    size = np.ptp(a, axis=0).max()
    np.testing.assert_allclose(a[0], np.zeros(3), atol=1e-12)
    assert np.abs(a - b).max() < 1e-6 * size
    ra, rb = out["ref", "recorded"], out["turned", "recorded"]
    assert np.abs(ra - rb).max() > 0.1 * size                  # the recorded poses differ ...
    np.testing.assert_allclose(ra @ rot.T, rb, atol=1e-6 * size)  # ... by exactly R
