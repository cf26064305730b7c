"""Integrators against exact ground truth: Frenet–Serret ODE curves and parametric curves with
exact signatures, 100–200 samples, non-uniform (blended minimum-jerk) timing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.linalg import expm
from trajsig.reproduce.frames import (
    accumulate_frames,
    darboux_rotation,
    hat,
    helix_chord,
    matrix_to_quat,
    orthonormality_error,
    quat_mul,
    quat_scan,
    quat_to_matrix,
    rotvec_to_quat,
)
from trajsig.reproduce.integrators import euler_python, integrate_darboux, integrate_euler, integrate_magnus4
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.speed import step_lengths
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves

CURVES = {
    "brief": lambda n, beta: curves.brief_curve(n=n, beta=beta),
    "linear_kappa": lambda n, beta: curves.linear_kappa_curve(n=n, beta=beta),
    "conical_helix": lambda n, beta: curves.conical_helix(n=n, beta=beta),
    "viviani": lambda n, beta: curves.viviani(n=n, beta=beta),
    "trefoil": lambda n, beta: curves.trefoil(n=n, beta=beta),
    "wobbly": lambda n, beta: curves.frenet_serret_curve(
        lambda s: (0.6 + 0.4 * np.cos(0.9 * s), -0.36 * np.sin(0.9 * s)),
        lambda s: (-0.3 + 0.5 * np.sin(0.5 * s), 0.25 * np.cos(0.5 * s)), 14.0, n=n, beta=beta),
}


def _errors(c, integrator):
    rep = reproduce(c.signature(), Variant(integrator=integrator))
    return float(np.abs(rep.xyz - c.xyz).max() / c.length), rep


# --- rotations and chords --------------------------------------------------------------


def test_darboux_rotation_matches_expm():
    rng = np.random.default_rng(1)
    k, t, h = rng.uniform(-2, 2, 20), rng.uniform(-2, 2, 20), rng.uniform(0, 0.5, 20)
    k[0] = t[0] = 0.0
    k[1] = 1e-9
    e = darboux_rotation(k, t, h)
    for i in range(20):
        kk = np.array([[0, -k[i], 0], [k[i], 0, -t[i]], [0, t[i], 0]])
        assert np.abs(e[i] - expm(h[i] * kk)).max() < 1e-14


def test_hat_is_cross_product():
    a, b = np.array([0.3, -1.2, 2.0]), np.array([1.0, 0.5, -0.7])
    assert np.allclose(hat(a) @ b, np.cross(a, b), atol=1e-15)


@pytest.mark.parametrize(("k", "t", "h"), [(1.3, 0.4, 0.7), (0.0, 0.8, 0.5), (0.9, 0.0, 1.1),
                                           (1e-7, 1e-7, 0.3), (2.0, -1.5, 1e-3)])
def test_helix_chord_against_quadrature(k, t, h):
    kk = np.array([[0, -k, 0], [k, 0, -t], [0, t, 0]])
    exact = np.array([quad(lambda u, j=j: expm(u * kk)[j, 0], 0, h, epsabs=1e-13, epsrel=1e-13)[0]
                      for j in range(3)])
    assert np.abs(helix_chord(np.array([k]), np.array([t]), np.array([h]))[0] - exact).max() < 1e-12


def test_chord_limits():
    h = np.array([0.4])
    assert np.allclose(helix_chord(np.array([0.0]), np.array([0.7]), h)[0], [0.4, 0, 0], atol=1e-16)
    k = 1.7
    arc = [np.sin(k * 0.4) / k, (1 - np.cos(k * 0.4)) / k, 0.0]
    assert np.allclose(helix_chord(np.array([k]), np.array([0.0]), h)[0], arc, atol=1e-15)


def test_quaternion_scan_equals_sequential_product():
    rng = np.random.default_rng(2)
    q = rotvec_to_quat(rng.normal(size=(1000, 3)) * 0.3)
    seq = np.empty_like(q)
    acc = np.array([1.0, 0, 0, 0])
    for i in range(q.shape[0]):
        acc = quat_mul(acc, q[i])
        seq[i] = acc
    scan = quat_scan(q)
    # q and −q are the same rotation
    assert np.abs(quat_to_matrix(scan) - quat_to_matrix(seq)).max() < 1e-12


def test_matrix_quaternion_round_trip():
    rng = np.random.default_rng(3)
    for phi in rng.normal(size=(50, 3)) * 2:
        r = quat_to_matrix(rotvec_to_quat(phi[None])[0])
        assert np.abs(quat_to_matrix(matrix_to_quat(r)) - r).max() < 1e-14


def test_frames_orthonormal_over_1e5_steps():
    n = 100_000
    rng = np.random.default_rng(4)
    k = 1.0 + 0.5 * np.sin(np.arange(n + 1) * 1e-3)
    t = 0.4 + 0.3 * rng.standard_normal(n + 1) * 0.01
    h = np.full(n, 0.05)
    _, frames = integrate_darboux(k, t, h, np.zeros(3), np.eye(3))
    assert orthonormality_error(frames).max() < 1e-10
    # magnus4 as well (bulk rotations, same scan)
    _, frames = integrate_magnus4(k, np.zeros(n + 1), t, np.zeros(n + 1), h, np.zeros(3), np.eye(3))
    assert orthonormality_error(frames).max() < 1e-10


# --- accuracy targets -------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize("n", [100, 200])
def test_darboux_and_magnus4_targets(name, n):
    c = CURVES[name](n, 0.7)
    e_d, rep = _errors(c, "darboux")
    e_m, _ = _errors(c, "magnus4")
    e_e, _ = _errors(c, "euler")
    assert e_d <= 1e-3, (name, n, e_d)
    assert e_m <= 1e-5, (name, n, e_m)
    # the paper's Euler is first order: clearly worse than both
    assert e_e > 5 * e_d
    assert rep.columns["frame_orth_err"].max() < 1e-12


def test_convergence_orders():
    errs = {k: [] for k in ("euler", "darboux", "magnus4")}
    for n in (200, 400):
        c = curves.brief_curve(n=n)
        for k in errs:
            errs[k].append(_errors(c, k)[0])
    order = {k: np.log2(v[0] / v[1]) for k, v in errs.items()}
    assert 0.8 < order["euler"] < 1.6  # first order (pre-asymptotic at these sizes)
    assert 1.8 < order["darboux"] < 2.3
    assert order["magnus4"] > 3.5


@pytest.mark.parametrize("n", [100, 150])
def test_helix_constant_speed_is_exact(n):
    c = curves.helix(a=2.0, b=0.5, turns=2.0, n=n, beta=0.0)
    for integ in ("darboux", "magnus4"):
        e, _ = _errors(c, integ)
        assert e <= 1e-9, integ
    e_euler, _ = _errors(c, "euler")
    assert e_euler > 1e-3


def test_euler_is_the_printed_method():
    """One step of Eqs. 7, 9, 12 by hand, and the compiled loop equals a plain Python loop."""
    k, t = np.array([0.8, 0.9]), np.array([0.3, 0.2])
    a, b = np.array([0.1]), np.array([0.12])
    xyz, frames = integrate_euler(k, t, a, b, np.zeros(3), np.eye(3))
    T2 = np.array([1, 0.08, 0])
    N2 = np.array([-0.08, 1, 0.03])
    B2 = np.array([0, -0.03, 1])
    assert np.allclose(frames[1][:, 0], T2 / np.linalg.norm(T2), atol=1e-15)
    assert np.allclose(frames[1][:, 1], N2 / np.linalg.norm(N2), atol=1e-15)
    assert np.allclose(frames[1][:, 2], B2 / np.linalg.norm(B2), atol=1e-15)
    assert np.allclose(xyz[1], T2 / np.linalg.norm(T2) * 0.12 / np.linalg.norm(T2), atol=1e-15)
    c = curves.brief_curve(n=60)
    dt = np.diff(c.t)
    args = (c.kappa, c.tau, c.speed[:-1] * dt, c.speed[1:] * dt, c.xyz[0], c.frames()[0])
    assert np.abs(integrate_euler(*args)[0] - euler_python(*args)).max() < 1e-12


def test_step_lengths_fourth_order():
    c = curves.brief_curve(n=120)
    ds = np.diff(c.s)
    e4 = np.abs(step_lengths(c.t, c.speed, 4) - ds).max()
    e2 = np.abs(step_lengths(c.t, c.speed, 2) - ds).max()
    assert e4 < 1e-8 * c.length
    assert e2 > 100 * e4


@settings(max_examples=15, deadline=None)
@given(k0=st.floats(0.2, 2.0), k1=st.floats(-0.5, 0.5), t0=st.floats(-1.0, 1.0),
       seed=st.integers(0, 10_000))
def test_rigid_pose_property(k0, k1, t0, seed):
    """Any start pose gives the default reproduction moved rigidly by that pose."""
    c = curves.frenet_serret_curve(lambda s: (k0 + k1 * np.sin(s), k1 * np.cos(s)),
                                   lambda s: (np.full_like(s, t0), np.zeros_like(s)), 6.0, n=80)
    sig = c.signature()
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    r = quat_to_matrix(q / np.linalg.norm(q))
    start = rng.normal(size=3) * 10
    base = reproduce(sig, Variant(start=np.zeros(3), frame=np.eye(3)))
    for integ in ("darboux", "magnus4", "euler"):
        moved = reproduce(sig, Variant(start=start, frame=r, integrator=integ))
        ref = reproduce(sig, Variant(start=np.zeros(3), frame=np.eye(3), integrator=integ))
        assert np.abs(moved.xyz - (ref.xyz @ r.T + start)).max() < 1e-9 * (1 + np.abs(start).max())
    assert np.abs(base.xyz[0]).max() == 0.0


def test_accumulate_frames_keeps_initial_frame():
    r = quat_to_matrix(rotvec_to_quat(np.array([[0.3, -0.2, 1.1]]))[0])
    f = accumulate_frames(r, rotvec_to_quat(np.zeros((3, 3))))
    assert np.abs(f - r).max() < 1e-15


def _darboux_reference(kappa, kappa_s, tau, tau_s, h, start, frame, gain, m):
    """The darboux step written with the bulk numpy pieces (quaternions, scan, helix chord) and
    the piece values by their formulas, for checking the compiled loop."""
    c = ((np.arange(m) + 0.5) / m)[None, :]

    def piece(y, d):
        y0, y1, d0, d1, hh = y[:-1, None], y[1:, None], d[:-1, None], d[1:, None], h[:, None]
        herm = ((2 * c**3 - 3 * c**2 + 1) * y0 + (c**3 - 2 * c**2 + c) * hh * d0
                + (-2 * c**3 + 3 * c**2) * y1 + (c**3 - c**2) * hh * d1)
        ok = np.isfinite(d0) & np.isfinite(d1)
        return np.where(ok, herm, y0 + c * (y1 - y0)).ravel()

    kb, tb, hp = piece(kappa, kappa_s), piece(tau, tau_s), np.repeat(h / m, m)
    q = rotvec_to_quat(np.column_stack([tb * hp, 0 * hp, kb * hp]))
    frames = quat_to_matrix(quat_scan(np.vstack([matrix_to_quat(frame), q])))
    steps = np.einsum("nij,nj->ni", frames[:-1], helix_chord(kb, tb, hp) * np.repeat(gain, m)[:, None])
    xyz = start + np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    return xyz[::m], frames[::m]


@pytest.mark.parametrize("m", [1, 2, 3])
def test_darboux_loop_matches_bulk_reference(m):
    """The compiled darboux loop equals the same method built from the vectorised rotation and
    chord functions (which are checked against expm and quadrature above), with missing slopes
    falling back to linear piece values and a per-step gain."""
    c = curves.trefoil(n=90, beta=0.8)
    h = step_lengths(c.t, c.speed, 4)
    ks, ts = c.kappa_s.copy(), c.tau_s.copy()
    ks[[5, 40]] = np.nan
    ts[60:63] = np.nan
    gain = np.linspace(0.5, 2.0, h.size)
    start, frame = c.xyz[0], c.frames()[0]
    xyz, frames = integrate_darboux(c.kappa, c.tau, h, start, frame, gain, kappa_s=ks, tau_s=ts, substeps=m)
    ref_xyz, ref_frames = _darboux_reference(c.kappa, ks, c.tau, ts, h, start, frame, gain, m)
    assert np.abs(xyz - ref_xyz).max() < 1e-11 * c.length
    assert np.abs(frames - ref_frames).max() < 1e-12
    # without derivative channels: endpoint averages (m = 1)
    xyz0, _ = integrate_darboux(c.kappa, c.tau, h, start, frame, substeps=m)
    nan = np.full(c.kappa.shape, np.nan)
    ref0, _ = _darboux_reference(c.kappa, nan, c.tau, nan, h, start, frame, np.ones(h.size), m)
    assert np.abs(xyz0 - ref0).max() < 1e-11 * c.length


@pytest.mark.parametrize("name", sorted(CURVES))
def test_darboux_target_pure_minimum_jerk(name):
    """β = 1 (zero speed at both ends), 100 samples: the hardest timing of the targets. One helix
    piece per step reached 1.07e-3 × L on the trefoil; two pieces cut every curve's error by ≈ 4
    (the method stays second order, test_convergence_orders)."""
    c = CURVES[name](100, 1.0)
    h = step_lengths(c.t, c.speed, 4)
    errs = []
    for m in (1, 2):
        xyz, _ = integrate_darboux(c.kappa, c.tau, h, c.xyz[0], c.frames()[0], kappa_s=c.kappa_s,
                                   tau_s=c.tau_s, substeps=m)
        errs.append(float(np.abs(xyz - c.xyz).max() / c.length))
    assert errs[1] <= 3e-4, errs
    assert 3.5 < errs[0] / errs[1] < 4.5, errs
    e_default, _ = _errors(c, "darboux")
    assert e_default == pytest.approx(errs[1], rel=1e-6)
