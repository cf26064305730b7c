"""reproduce.pose: the fitted start pose makes describe → reproduce give back the original
positions without any alignment, on clean and noisy analytic curves, through inflections, for
both estimators and for the pose-dependent variants; the fit itself against exact answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import SHARED_DATA
from trajsig.reproduce.pose import fit_pose, fit_pose_full, pose_target, rigid_fit, with_fitted_pose
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.matching.alignment import aligned_errors, kabsch
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.trajectory import Trajectory

DATA = SHARED_DATA


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    a = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    b = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    c = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return c @ b @ a


@pytest.mark.parametrize(("name", "make"), [
    ("brief", lambda: curves.brief_curve(n=150)),
    ("helix", lambda: curves.helix(n=150)),
    ("trefoil", lambda: curves.trefoil(n=150)),
    ("viviani", lambda: curves.viviani(n=150)),
    ("conical", lambda: curves.conical_helix(n=150)),
])
def test_clean_round_trip_without_alignment(name, make):
    """Measured max error / L: brief 4.6e-6, helix 6.5e-9, trefoil 2.7e-5, viviani 1.9e-6."""
    c = make()
    sig = with_fitted_pose(describe(c.trajectory))
    rep = reproduce(sig)
    err = np.abs(rep.xyz - c.xyz).max()
    assert err <= 5e-3 * c.length
    assert err <= 1e-4 * c.length, name  # far better than the contract bound
    assert sig.params["pose"] == "fitted" and sig.params["pose_pairs"] == len(sig)
    assert sig.params["pose_rms"] <= 1e-4 * c.length
    np.testing.assert_allclose(sig.start, c.xyz[0], atol=1e-4 * c.length)
    np.testing.assert_allclose(sig.frame, c.frames()[0], atol=1e-3)  # the true start frame


def test_zero_speed_ends():
    """Minimum-jerk timing (speed 0 at both ends, ``stop`` samples, κ NaN there): the Frenet frame
    at the first sample is undefined and its reproduction is off by 0.47 L (measured); the fitted
    pose retraces the curve (measured 1.5e-8 L)."""
    c = curves.helix(n=150, beta=1.0)
    sig = describe(c.trajectory)
    assert sig.flags["stop"][0] and np.isnan(sig.kappa[0])
    assert np.abs(reproduce(with_fitted_pose(sig)).xyz - c.xyz).max() < 1e-6 * c.length


@pytest.mark.parametrize("make", [lambda: curves.brief_curve(n=200), lambda: curves.viviani(n=150)])
def test_joint_estimator_round_trip(make):
    """The joint estimator's described positions (merged samples) are the target."""
    c = make()
    sig = describe(c.trajectory, estimator="joint")
    fitted = with_fitted_pose(sig)
    k0 = sig.lost_start
    ref = c.xyz[k0:k0 + len(sig)]
    assert np.abs(reproduce(fitted).xyz - ref).max() <= 1e-3 * c.length
    # the source trajectory as target, read at the signature's times: the same pose
    by_traj = with_fitted_pose(sig, c.trajectory)
    np.testing.assert_allclose(by_traj.frame, fitted.frame, atol=1e-12)
    np.testing.assert_allclose(by_traj.start, fitted.start, atol=1e-12)


def test_noisy_round_trip_retraces_truth():
    """Noise 1e-3 × extent: the Frenet start frame is an extrapolation and its reproduction is
    rotated (measured rms/L: helix 0.23, brief 0.13, trefoil 0.025); from the fitted pose the raw
    error to the TRUE curve is the shape error (measured rms/L: helix 2.1e-3, brief 3.4e-3,
    trefoil 2.0e-3; after the best rigid alignment to the truth the same to 3 digits)."""
    # the absolute level is the estimator's shape error (trefoil over 10 seeds: 2e-3 .. 2.1e-2),
    # so its bounds are loose; the pose itself is held by the ratios below
    for c, bound in ((curves.helix(n=150), 1e-2), (curves.brief_curve(n=150), 1.5e-2),
                     (curves.trefoil(n=150), 1e-2)):
        rng = np.random.default_rng(1)
        ext, length = extent(c.xyz), c.length
        fitted, frenet, shape = [], [], []
        for _ in range(2):
            tr = Trajectory(c.t, c.xyz + rng.normal(0, 1e-3 * ext, c.xyz.shape))
            sig = describe(tr)
            fs = with_fitted_pose(sig)
            rep = reproduce(fs).xyz
            fitted.append(_rms(rep, c.xyz) / length)
            shape.append(aligned_errors(c.xyz, rep)[0] / length)
            frenet.append(_rms(reproduce(sig).xyz, c.xyz) / length)
            # the pose fits the described positions: nothing left for an alignment to remove
            assert fs.params["pose_rms"] == pytest.approx(aligned_errors(sig.extras["xyz"], rep)[0], rel=1e-6)
        assert np.mean(fitted) < bound
        assert np.mean(fitted) < 1.05 * np.mean(shape)
        assert np.mean(fitted) < 0.25 * np.mean(frenet)


@pytest.mark.parametrize("estimator", ["polyfit", "joint"])
def test_inflection_s_curve_with_signed_curvature(estimator):
    """Planar-ish S-curve with inflections (κ = 0 at both ends); measured max/L 5.7e-6 (polyfit),
    3.4e-5 (joint)."""
    x = np.linspace(0, 2 * np.pi, 150)
    xyz = np.column_stack([x, np.sin(x), 0.1 * x])
    traj = Trajectory(np.linspace(0, 6, 150), xyz)
    sig = with_fitted_pose(describe(traj, estimator=estimator, sign_continuous=True))
    k0 = sig.lost_start
    assert np.abs(reproduce(sig).xyz - xyz[k0:k0 + len(sig)]).max() < 2e-4 * traj.arc_length()


def test_variants_from_the_fitted_pose():
    """reverse, skip and scale act on the fitted pose as on any stored pose."""
    c = curves.brief_curve(n=150)
    rng = np.random.default_rng(3)
    tr = Trajectory(c.t, c.xyz + rng.normal(0, 1e-3 * extent(c.xyz), c.xyz.shape))
    sig = with_fitted_pose(describe(tr))
    fwd = reproduce(sig)
    shape = aligned_errors(c.xyz, fwd.xyz)[0]
    # reversed: the forward reproduction backwards, so it retraces the original backwards
    rev = reproduce(sig, Variant(reverse=True))
    np.testing.assert_allclose(rev.xyz[0], fwd.xyz[-1], atol=1e-9)
    assert _rms(rev.xyz, c.xyz[::-1]) < 1.5 * shape + 1e-3 * c.length
    # scaled about the start
    big = reproduce(sig, Variant(scale=2.0))
    np.testing.assert_allclose(big.xyz, sig.start + 2.0 * (fwd.xyz - sig.start), atol=1e-9 * c.length)
    # partial: the piece starts at the stored start and matches its part of the curve up to a
    # rigid motion
    part = reproduce(sig, Variant(skip_first=20, skip_last=10))
    np.testing.assert_allclose(part.xyz[0], sig.start, atol=1e-12)
    assert aligned_errors(c.xyz[20:-10], part.xyz)[0] < 1.5 * shape + 1e-3 * c.length


def test_fitted_pose_through_npz(tmp_path):
    c = curves.trefoil(n=120)
    sig = describe(c.trajectory)
    fs = with_fitted_pose(sig)
    save_signature(fs, tmp_path / "s.npz")
    back = load_signature(tmp_path / "s.npz")
    assert back.params["pose"] == "fitted" and back.params["pose_integrator"] == "darboux"
    assert np.array_equal(reproduce(back).xyz, reproduce(fs).xyz)
    np.testing.assert_array_equal(back.extras["frenet_frame"], sig.frame)
    again = with_fitted_pose(back)  # refitting keeps the estimator's pose, not the fitted one
    np.testing.assert_array_equal(again.extras["frenet_start"], sig.start)
    np.testing.assert_allclose(again.frame, fs.frame, atol=1e-12)


@settings(max_examples=5, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-1.5, 1.5), st.floats(-np.pi, np.pi),
       st.floats(-5.0, 5.0))
def test_fitted_pose_is_equivariant(rx, ry, rz, shift):
    """Moving the trajectory rigidly moves the fitted pose by the same motion."""
    c = curves.viviani(n=80)
    rng = np.random.default_rng(0)
    noisy = c.xyz + rng.normal(0, 1e-3 * extent(c.xyz), c.xyz.shape)
    rot, off = _rotation(rx, ry, rz), np.array([shift, -2.0 * shift, 0.5])
    a = with_fitted_pose(describe(Trajectory(c.t, noisy)))
    b = with_fitted_pose(describe(Trajectory(c.t, noisy @ rot.T + off)))
    np.testing.assert_allclose(b.frame, rot @ a.frame, atol=1e-6)
    np.testing.assert_allclose(b.start, rot @ a.start + off, atol=1e-6 * c.length)


def test_fit_recovers_a_known_pose_exactly():
    """A signature reproduced from a known pose: fit_pose gives that pose back (to rounding)."""
    c = curves.brief_curve(n=100)
    exact = c.signature()
    rot, start = _rotation(0.3, -0.7, 2.1), np.array([1.0, -2.0, 3.0])
    target = reproduce(exact, Variant(start=start, frame=rot @ c.frames()[0])).xyz
    s, f = fit_pose(exact, target)
    np.testing.assert_allclose(f, rot @ c.frames()[0], atol=1e-12)
    np.testing.assert_allclose(s, start, atol=1e-12)
    fit = fit_pose_full(exact, target, integrator="magnus4")
    assert fit.integrator == "magnus4" and fit.rms < 1e-4 * c.length  # other integrator: close
    # NaN rows of the target are skipped
    holes = np.array(target)
    holes[10:40] = np.nan
    s2, f2 = fit_pose(exact, holes)
    np.testing.assert_allclose(f2, f, atol=1e-12)
    np.testing.assert_allclose(s2, s, atol=1e-12)
    assert np.isnan(fit_pose_full(exact, holes).residuals[10:40]).all()


def test_weights():
    """Zero weight on a corrupted tail: the pose is the clean one; equal weights are not."""
    c = curves.brief_curve(n=100)
    sig = describe(c.trajectory)
    bad = np.array(sig.extras["xyz"])
    bad[-20:] += 0.5 * c.length
    w = np.ones(len(sig))
    w[-20:] = 0.0
    s0, f0 = fit_pose(sig, weights=w)
    s1, f1 = fit_pose(sig, bad, weights=w)
    np.testing.assert_allclose(f1, f0, atol=1e-12)  # the corrupted rows play no part
    np.testing.assert_allclose(s1, s0, atol=1e-12 * c.length)
    np.testing.assert_allclose(f1, fit_pose(sig)[1], atol=1e-4)  # and the pose is the clean one
    _, f2 = fit_pose(sig, bad)
    assert np.abs(f2 - f0).max() > 1e-2


def test_weighted_rigid_fit_equals_repeated_rows():
    """Integer weights ≡ repeating rows (the mirrored-set Kabsch is the weighted one)."""
    rng = np.random.default_rng(7)
    p = rng.normal(size=(30, 3))
    y = p @ _rotation(0.4, 0.2, -1.0).T + 3.0 + rng.normal(0, 0.3, p.shape)
    w = rng.integers(1, 5, size=30).astype(float)
    rot, c = rigid_fit(y, p, w)
    r_ref, c_ref, _ = kabsch(np.repeat(y, w.astype(int), axis=0), np.repeat(p, w.astype(int), axis=0))
    np.testing.assert_allclose(rot, r_ref, atol=1e-12)
    np.testing.assert_allclose(c, c_ref, atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)


def test_bad_input():
    c = curves.helix(n=60)
    sig = describe(c.trajectory)
    with pytest.raises(InputError, match=r"\(60, 3\)"):
        fit_pose(sig, c.xyz[:50])
    with pytest.raises(InputError, match="weights"):
        fit_pose(sig, weights=-np.ones(60))
    with pytest.raises(InputError, match="weights must be 60"):
        fit_pose(sig, weights=np.ones(3))
    with pytest.raises(InputError, match="extras 'xyz'"):
        fit_pose(c.signature())
    with pytest.raises(InputError, match="does not cover"):
        pose_target(sig, Trajectory(c.t + 100.0, c.xyz))
    holes = np.full((60, 3), np.nan)
    holes[:2] = c.xyz[:2]
    with pytest.raises(TooShortError, match="at least 3"):
        fit_pose(sig, holes)


@pytest.mark.skipif(not (DATA / "trajectories" / "msr_action3d_real3d").is_dir(), reason="no shared data")
def test_real_msr_circle():
    """MSR Action3D 'draw circle' right hand (Kinect, 15 fps): from the fitted pose the raw error
    to the recorded positions equals the best rigid alignment's (measured 33.7 mm on s01_e01,
    vs 104.7 mm from the Frenet pose)."""
    f = DATA / "trajectories" / "msr_action3d_real3d" / "a09_s01_e01_skeleton3D.txt"
    if not f.is_file() or f.stat().st_size == 0:
        pytest.skip("file absent")
    hand = np.loadtxt(f).reshape(-1, 20, 4)[:, 11, :3]
    tr = Trajectory(np.arange(len(hand)) / 15.0, hand)
    sig = describe(tr)
    fs = with_fitted_pose(sig, tr)
    rep = reproduce(fs).xyz
    raw, best = _rms(rep, hand), aligned_errors(hand, rep)[0]
    assert raw < 1.001 * best + 1e-9
    assert raw < 0.5 * _rms(reproduce(sig).xyz, hand)
    assert raw < 0.05 * tr.arc_length()
