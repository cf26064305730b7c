"""describe → reproduce on clean curves gives back the original, through files too; metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.reproduce.metrics import reproduction_metrics
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.trajectory import Trajectory

DATA = SHARED_DATA


def _described_part(c, sig):
    k0 = sig.lost_start
    return c.xyz[k0:k0 + len(sig)], c.t[k0:k0 + len(sig)]


@pytest.mark.parametrize(("name", "make"), [
    ("brief", lambda: curves.brief_curve(n=120)),
    ("trefoil", lambda: curves.trefoil(n=100)),
    ("viviani", lambda: curves.viviani(n=100)),
    ("conical", lambda: curves.conical_helix(n=150)),
    ("helix", lambda: curves.helix(n=100)),
])
def test_polyfit_round_trip(name, make):
    c = make()
    sig = describe(c.trajectory)
    ref, t = _described_part(c, sig)
    for integ in ("darboux", "magnus4"):
        rep = reproduce(sig, Variant(integrator=integ))
        assert np.array_equal(rep.t, sig.t)
        np.testing.assert_allclose(rep.t, t, rtol=0, atol=1e-12)
        assert np.abs(rep.xyz - ref).max() <= 5e-3 * c.length, (name, integ)


@pytest.mark.parametrize("make", [lambda: curves.brief_curve(n=200), lambda: curves.viviani(n=150)])
def test_joint_round_trip(make):
    c = make()
    sig = describe(c.trajectory, estimator="joint")
    ref, _ = _described_part(c, sig)
    rep = reproduce(sig)
    assert np.abs(rep.xyz - ref).max() <= 5e-3 * c.length


def test_round_trip_through_npz(tmp_path):
    c = curves.trefoil(n=120)
    sig = describe(c.trajectory)
    save_signature(sig, tmp_path / "s.npz")
    back = load_signature(tmp_path / "s.npz")
    a, b = reproduce(sig), reproduce(back)
    assert np.array_equal(a.xyz, b.xyz)
    assert np.abs(a.xyz - c.xyz).max() <= 5e-3 * c.length


def test_csv_signature_starts_at_origin(tmp_path):
    c = curves.brief_curve(n=100)
    save_signature(c.signature(), tmp_path / "s.csv")
    rep = reproduce(load_signature(tmp_path / "s.csv"))
    assert np.array_equal(rep.xyz[0], np.zeros(3))
    moved = c.trajectory.transformed(c.frames()[0].T, -c.frames()[0].T @ c.xyz[0])
    assert np.abs(rep.xyz - moved.xyz).max() < 1e-3 * c.length


def test_metrics_rank_integrators():
    c = curves.brief_curve(n=150)
    sig = describe(c.trajectory)
    m_d = reproduction_metrics(sig, reproduce(sig), c.trajectory)
    m_e = reproduction_metrics(sig, reproduce(sig, Variant(integrator="euler")), c.trajectory)
    assert m_d["correspondence"] == "index" and m_d["n_pairs"] == len(sig)
    assert m_d["max"] < 1e-3 * c.length
    assert m_e["rms"] > 20 * m_d["rms"]
    assert m_e["ubar"] > 5 * m_d["ubar"]
    assert abs(m_d["arc_length_ratio"] - 1) < 1e-4
    assert m_d["frame_orth_err"] < 1e-12 < 1e-3 < m_e["frame_orth_err"]
    # ū of Eq. 15 is 2u/(P+Q)
    assert abs(m_d["ubar"] - 2 * m_d["u"] / (m_d["n_reference"] + m_d["n_reproduction"])) < 1e-12


def test_metrics_on_variants():
    c = curves.brief_curve(n=150)
    sig = describe(c.trajectory)
    half = reproduce(sig, Variant(resample_step=0.5))
    m = reproduction_metrics(sig, half, c.trajectory)
    assert m["n_pairs"] == len(sig)  # the original samples are every second row
    assert m["max"] < 1e-3 * c.length
    assert abs(m["arc_length_ratio"] - 1) < 1e-4
    big = reproduce(sig, Variant(scale=1.7, start=[10, 20, 30]))
    m = reproduction_metrics(sig, big, c.trajectory, align_scale=True)
    assert abs(m["arc_length_ratio"] - 1.7) < 1e-3
    assert m["max"] < 2e-3 * c.length
    rev = reproduce(sig, Variant(reverse=True))
    m_rev = reproduction_metrics(sig, rev, c.trajectory)
    assert m_rev["max"] < 1e-3 * c.length
    base = reproduction_metrics(sig, reproduce(sig), c.trajectory)
    assert m_rev["ubar"] < 3 * base["ubar"]  # compared with the reversed reference
    lin = reproduction_metrics(sig, half, c.trajectory)
    herm = reproduction_metrics(sig, reproduce(sig, Variant(resample_step=0.5, resample_method="hermite")),
                                c.trajectory)
    assert herm["ubar"] < 0.2 * lin["ubar"]


def _msr_right_hand(path: Path) -> Trajectory:
    rows = np.loadtxt(path)
    hand = rows.reshape(-1, 20, 4)[:, 12, :3]  # right hand (SOURCE.txt)
    return Trajectory.from_positions(hand, rate_hz=15.0)


def test_real_data_invariance():
    """A real Kinect hand trajectory (MSR Action3D 'draw circle', 38 noisy samples): the
    reproduction keeps the described arc length, and describing a rigidly moved copy reproduces
    the same curve moved rigidly (the pipeline is Euclidean-invariant end to end). Positional
    agreement with the raw samples is poor on such data (sharp, noisy turns: κ up to ~90 /m) and
    is reported by bench/paper_experiments.py, not asserted here."""
    folder = DATA / "trajectories" / "msr_action3d_real3d"
    if not folder.is_dir():
        pytest.skip("shared data folder absent")
    path = folder / "a09_s01_e01_skeleton3D.txt"
    if not path.is_file():
        pytest.skip("MSR sample a09_s01_e01 absent")
    traj = _msr_right_hand(path)
    sig = describe(traj)
    rep = reproduce(sig)
    assert abs(rep.arc_length() / traj.arc_length() - 1) < 0.05
    assert np.all(np.isfinite(rep.xyz))
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    moved = traj.transformed(q, [1.0, -2.0, 0.5])
    rep_m = reproduce(describe(moved))
    expect = rep.xyz @ q.T + np.array([1.0, -2.0, 0.5])
    assert np.abs(rep_m.xyz - expect).max() < 1e-6
    # Eq. 14 on real data: a gain of 3.2 is a scaling by 3.2
    gained, scaled = reproduce(sig, Variant(speed_gain=3.2)), reproduce(sig, Variant(scale=3.2))
    assert np.abs(gained.xyz - scaled.xyz).max() < 1e-10


@pytest.mark.parametrize("estimator", ["polyfit", "joint"])
def test_inflections_round_trip_with_signed_curvature(estimator):
    """A planar S-curve with inflections (two at its ends, κ = 0 there): with sign-continuous κ
    the reproduction follows it; the 0/0 torsion spike at κ = 0 (|τ| ~ 1e5) is ignored."""
    x = np.linspace(0, 2 * np.pi, 150)
    xyz = np.column_stack([x, np.sin(x), 0.1 * x])
    traj = Trajectory(np.linspace(0, 6, 150), xyz)
    sig = describe(traj, estimator=estimator, sign_continuous=True)
    k0 = sig.lost_start
    for integ in ("darboux", "magnus4"):
        rep = reproduce(sig, Variant(integrator=integ))
        assert np.abs(rep.xyz - xyz[k0:k0 + len(sig)]).max() < 5e-4 * traj.arc_length()


def test_torsion_ignored_where_curvature_vanishes():
    c = curves.brief_curve(n=100)
    sig = c.signature()
    kappa = sig.kappa.copy()
    kappa[0] = 0.0
    tau = sig.tau.copy()
    a = reproduce(sig.replace(kappa=kappa, tau=tau))
    tau[0] = 1e5  # an estimator's 0/0 at an inflection
    b = reproduce(sig.replace(kappa=kappa, tau=tau))
    tau[0] = 0.0
    z = reproduce(sig.replace(kappa=kappa, tau=tau))
    assert np.abs(b.xyz - z.xyz).max() < 1e-12
    assert np.abs(a.xyz - c.xyz).max() < 1e-2 * c.length
