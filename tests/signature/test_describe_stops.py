"""Trajectories that start or end at rest (a hand waiting before it signs)."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import Trajectory
from trajsig.signature.curves import helix
from trajsig.signature.estimation.describe import describe


def _dwelling_helix(noise: float, seed: int = 0) -> tuple[Trajectory, np.ndarray]:
    c = helix(a=0.1, b=0.03, turns=1.0, n=120, duration=4.8, beta=1.0)   # zero speed at both ends
    xyz = np.vstack([np.repeat(c.xyz[:1], 10, axis=0), c.xyz, np.repeat(c.xyz[-1:], 10, axis=0)])
    t = np.arange(xyz.shape[0]) / 25.0
    rng = np.random.default_rng(seed)
    return Trajectory(t, xyz + noise * rng.standard_normal(xyz.shape)), c.T[1]


def test_start_at_rest_gives_the_tangent_of_the_first_motion():
    for noise in (0.0, 1e-5, 1e-4):
        traj, t_true = _dwelling_helix(noise)
        sig = describe(traj)
        if noise == 0.0:
            assert sig.flags["stop"][:10].all()
            assert np.isnan(sig.kappa[:10]).all()      # undefined at rest, never invented
        # the stored frame's tangent is the direction the hand sets off in, not noise
        assert float(sig.frame[:, 0] @ t_true) > 0.95
        np.testing.assert_allclose(sig.frame.T @ sig.frame, np.eye(3), atol=1e-12)


def test_never_moving_is_a_clear_error():
    t = np.arange(30) / 25.0
    traj = Trajectory(t, np.zeros((30, 3)))
    with pytest.raises(ValueError) as e:
        describe(traj)
    assert "never moves" in str(e.value) or "stationary" in str(e.value), str(e.value)
