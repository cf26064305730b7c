"""Sign-like paths with minimum-jerk timing (capture.paths) against closed-form values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.errors import CaptureError
from trajsig.capture.paths import SHAPES, HandPath, minimum_jerk, minimum_jerk_via_points


def test_minimum_jerk_profile_values_and_rest_at_ends() -> None:
    tau = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(minimum_jerk(tau), [0.0, 0.103515625, 0.5, 0.896484375, 1.0], atol=1e-15)
    h = 1e-4
    for t0 in (0.0, 1.0):
        # velocity and acceleration vanish at both ends (one-sided differences)
        q = np.array([t0, t0 + h, t0 + 2 * h]) if t0 == 0 else np.array([t0 - 2 * h, t0 - h, t0])
        x = minimum_jerk(q)
        assert abs(x[1] - x[0]) / h < 1e-6
        assert abs(x[2] - 2 * x[1] + x[0]) / h**2 < 1e-2
    # peak speed of the normalised profile is 15/8 at tau = 1/2
    t = np.linspace(0, 1, 20001)
    v = np.gradient(minimum_jerk(t), t)
    assert v.max() == pytest.approx(1.875, rel=1e-6)


def test_via_points_are_reached_at_segment_ends() -> None:
    via = np.array([[0, 0, 1.0], [0.1, 0, 1.0], [0.1, 0.2, 0.9]])
    d = np.array([0.5, 1.0])
    p = minimum_jerk_via_points(via, d, np.array([0.0, 0.5, 1.5, 0.25]))
    np.testing.assert_allclose(p[:3], via, atol=1e-15)
    np.testing.assert_allclose(p[3], [0.05, 0, 1.0], atol=1e-15)
    with pytest.raises(CaptureError):
        minimum_jerk_via_points(via, np.array([1.0, -1.0]), np.zeros(1))


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_paths_are_sign_sized_about_a_metre_away_and_smooth(shape: str) -> None:
    path = HandPath(shape=shape, extent=0.25, duration=4.0)
    _, xyz = path.sample(100, fps=25.0)
    ext = np.ptp(xyz, axis=0)
    assert 0.1 <= max(ext[:2]) <= 0.3
    assert np.all(np.abs(xyz[:, 2] - 1.0) < 0.1)
    v = np.linalg.norm(np.diff(xyz, axis=0), axis=1) * 25.0
    assert v[0] < 0.02 and v.max() < 1.0            # starts at rest, human speeds (m/s)
    assert np.max(np.abs(np.diff(v))) * 25 < 10.0    # bounded acceleration (m/s^2)


@settings(max_examples=15, deadline=None)
@given(st.floats(0.1, 0.3), st.floats(2.0, 6.0), st.integers(1, 4))
def test_arc_length_is_traversed_start_to_end(extent: float, duration: float, strokes: int) -> None:
    path = HandPath(shape="figure8", extent=extent, duration=duration, n_strokes=strokes)
    t = np.linspace(0, duration, 400)
    p = path.positions(t)
    np.testing.assert_allclose(p[0], path.curve(np.array([0.0]))[0], atol=1e-12)
    np.testing.assert_allclose(p[-1], path.curve(np.array([1.0]))[0], atol=1e-9)
    dense = path.curve(np.linspace(0, 1, 4001))
    total = np.linalg.norm(np.diff(dense, axis=0), axis=1).sum()
    trav = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    assert trav == pytest.approx(total, rel=2e-3)


def test_bad_path_parameters() -> None:
    with pytest.raises(CaptureError, match="unknown path shape"):
        HandPath(shape="zigzag")
    with pytest.raises(CaptureError):
        HandPath(extent=-1)
