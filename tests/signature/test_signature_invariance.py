"""Invariance of the signature (docs/estimation.md, Invariance), property-tested with hypothesis."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import choose_windows, noise_sigma
from trajsig.signature.trajectory import Trajectory

BASE = curves.brief_curve(n=120)
TRAJ = BASE.trajectory
REF = {est: describe(TRAJ, est, window=9, degree=6) if est == "polyfit" else describe(TRAJ, est)
       for est in ("polyfit", "joint")}


def _rotation(q: np.ndarray) -> np.ndarray:
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _sig(traj: Trajectory, est: str):
    return describe(traj, est, window=9, degree=6) if est == "polyfit" else describe(traj, est)


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> None:
    scale = np.nanmax(np.abs(b))
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * scale)


quat = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)
shift = st.lists(st.floats(-50, 50), min_size=3, max_size=3)
ests = st.sampled_from(["polyfit", "joint"])


@settings(max_examples=8, deadline=None)
@given(q=quat, d=shift, est=ests)
def test_rigid_motion(q, d, est) -> None:
    ref = REF[est]
    s = _sig(TRAJ.transformed(_rotation(np.array(q)), np.array(d)), est)
    for ch, tol in (("kappa", 1e-9), ("tau", 1e-7), ("kappa_s", 1e-7), ("tau_s", 1e-5), ("speed", 1e-9)):
        _close(getattr(s, ch), getattr(ref, ch), tol)
    np.testing.assert_allclose(s.frame, _rotation(np.array(q)) @ ref.frame, atol=1e-8)


@settings(max_examples=6, deadline=None)
@given(delta=st.floats(0.01, 100), est=ests)
def test_scaling(delta, est) -> None:
    ref = REF[est]
    s = _sig(TRAJ.with_xyz(TRAJ.xyz * delta), est)
    _close(s.kappa * delta, ref.kappa, 1e-9)
    _close(s.tau * delta, ref.tau, 1e-7)
    _close(s.kappa_s * delta**2, ref.kappa_s, 1e-7)
    _close(s.tau_s * delta**2, ref.tau_s, 1e-5)
    _close(s.speed / delta, ref.speed, 1e-9)


@settings(max_examples=4, deadline=None)
@given(axis=st.integers(0, 2), est=ests)
def test_mirror_flips_torsion(axis, est) -> None:
    ref = REF[est]
    m = np.eye(3)
    m[axis, axis] = -1
    s = _sig(TRAJ.with_xyz(TRAJ.xyz @ m), est)
    _close(s.kappa, ref.kappa, 1e-9)
    _close(s.tau, -ref.tau, 1e-7)
    _close(s.tau_s, -ref.tau_s, 1e-5)


def test_reversal() -> None:
    for est in ("polyfit", "joint"):
        ref = REF[est]
        rev = Trajectory(TRAJ.t[-1] - TRAJ.t[::-1], TRAJ.xyz[::-1])
        s = _sig(rev, est)
        _close(s.kappa[::-1], ref.kappa, 1e-9)
        _close(s.tau[::-1], ref.tau, 1e-7)
        _close(s.kappa_s[::-1], -ref.kappa_s, 1e-7)
        _close(s.tau_s[::-1], -ref.tau_s, 1e-5)


def test_reparameterisation() -> None:
    """Uniform vs graded timing of the same curve: same values at the same arc length."""
    a = curves.brief_curve(n=200, beta=0.0)
    b = curves.brief_curve(n=300, beta=0.7)
    sa, sb = describe(a.trajectory), describe(b.trajectory)
    inner = slice(10, -10)
    for ch in ("kappa", "tau"):
        va = np.interp(b.s[inner], a.s, getattr(sa, ch))
        assert np.max(np.abs(va - getattr(sb, ch)[inner])) < 1e-3
    np.testing.assert_allclose(sb.speed, b.speed, rtol=1e-3)


@settings(max_examples=6, deadline=None)
@given(lo=st.integers(0, 40), length=st.integers(40, 70))
def test_partial_trajectory_is_a_restriction(lo, length) -> None:
    hi = min(lo + length, len(TRAJ))
    for est, cut in (("polyfit", 4), ("joint", 0)):
        ref = REF[est]
        s = _sig(TRAJ.slice(lo, hi), est)
        if est == "polyfit":
            sl_ref = slice(lo + cut, hi - cut)
            sl = slice(cut, len(s) - cut)
        else:  # joint: sample k of the part is sample lo + k of the whole (both lose 3)
            sl_ref = slice(lo, hi - 6)
            sl = slice(0, len(s))
        for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed"):
            np.testing.assert_allclose(getattr(s, ch)[sl], getattr(ref, ch)[sl_ref], rtol=1e-7, atol=1e-9)


NOISY = curves.viviani(n=23)
NOISY_XYZ = NOISY.xyz + np.random.default_rng(4).normal(0, 2e-3, NOISY.xyz.shape)
NOISY_REF = (noise_sigma(NOISY_XYZ, t=NOISY.t), choose_windows(NOISY.t, NOISY_XYZ))


@settings(max_examples=10, deadline=None)
@given(q=quat, d=shift)
def test_noise_estimate_and_window_rotation_invariant(q, d) -> None:
    """σ̂ uses only the lengths of the difference 3-vectors, so a rigid motion leaves it (and the
    window chosen from it) unchanged (a per-axis MAD gave 8.6e-6 vs 1.2e-5 on a case like this)."""
    x = NOISY_XYZ @ _rotation(np.array(q)).T + np.array(d)
    s = noise_sigma(x, t=NOISY.t)
    assert s == pytest.approx(NOISY_REF[0], rel=1e-9)
    ch = choose_windows(NOISY.t, x)
    assert ch.half_widths == NOISY_REF[1].half_widths and ch.degrees == NOISY_REF[1].degrees
    assert ch.tau_half_width == NOISY_REF[1].tau_half_width

