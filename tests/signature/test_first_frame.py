"""The stored initial frame [T N B] when the first samples' normal is undefined."""

from __future__ import annotations

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.describe_common import _first_frame

from trajsig.importers import read_auslan_sign

AUSLAN = SHARED_DATA / "trajectories" / "auslan_powerglove"


def _frames(n: int, tangent: np.ndarray, normal: np.ndarray) -> np.ndarray:
    f = np.empty((n, 3, 3))
    f[:, :, 0] = tangent
    f[:, :, 1] = normal
    f[:, :, 2] = np.cross(tangent, normal)
    return f


def test_a_nan_normal_marked_defined_takes_the_next_defined_normal():
    # sample 0: tangent finite, normal NaN (r' x r'' exactly 0) although its κ passed the floor
    f = _frames(5, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    f[0, :, 1:] = np.nan
    out = _first_frame(f, np.ones(5, dtype=bool))
    np.testing.assert_allclose(out, f[1], atol=1e-12)


def test_a_next_normal_along_the_tangent_falls_back_to_the_farthest_axis():
    t = np.array([0.0, 1.0, 0.0])
    f = _frames(4, t, np.array([1.0, 0.0, 0.0]))
    f[0, :, 1:] = np.nan
    f[1:, :, 1] = t  # degenerate: a "normal" along the tangent
    out = _first_frame(f, np.array([False, True, True, True]))
    np.testing.assert_allclose(out.T @ out, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(out[:, 0], t, atol=1e-12)
    assert np.all(np.isfinite(out))


@pytest.mark.skipif(not AUSLAN.is_dir(), reason="../shared/data not present")
@pytest.mark.parametrize("sign", ["andrew2/draw4.sign", "andrew3/joke0.sign"])
def test_quantised_glove_recordings_that_start_exactly_straight(sign):
    # PowerGlove positions are quantised (1/64); these two start with x = z = 0 exactly, so the
    # main fit's normal at sample 0 is undefined while the edge κ is not ("SVD did not converge")
    traj = read_auslan_sign(AUSLAN / sign)
    sig = describe(traj)
    np.testing.assert_allclose(sig.frame.T @ sig.frame, np.eye(3), atol=1e-12)
    assert np.isfinite(sig.kappa).mean() > 0.5
