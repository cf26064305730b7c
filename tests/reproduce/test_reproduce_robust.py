"""Reproduction of measured signatures: hands at rest (speed → 0), stops, noisy derivative
channels, NaN torsion, and the ``trajsig reproduce`` variants on describe output of noisy data
with lost samples (follow-up to issue 3)."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.capture.paths import HandPath
from trajsig.reproduce.channels import fill_torsion, gate_derivative
from trajsig.reproduce.reproduce import reproduce, reproduce_full
from trajsig.reproduce.speed import clip_rest_speed, step_lengths
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

from trajsig.cli import main


def _kabsch_err(p: np.ndarray, q: np.ndarray) -> float:
    """Max distance between p (n, 3) and q (n, 3) after the best proper rigid motion of p."""
    cp, cq = p.mean(axis=0), q.mean(axis=0)
    u, _, vt = np.linalg.svd((p - cp).T @ (q - cq))
    d = np.sign(np.linalg.det(u @ vt))
    r = (u * [1.0, 1.0, d]) @ vt
    return float(np.linalg.norm((p - cp) @ r + cq - q, axis=1).max())


def _arc(xyz: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())


def _hand(shape: str, strokes: int, n: int, fps: float, noise: float = 0.0, seed: int = 0):
    t, xyz = HandPath(shape, duration=3, n_strokes=strokes).sample(n, fps)
    obs = xyz + np.random.default_rng(seed).normal(0.0, noise, xyz.shape) if noise else xyz
    return t, xyz, obs


# --- step lengths at rest --------------------------------------------------------------------

def test_step_lengths_never_negative_where_speed_falls_to_zero():
    """The describe speed channel of a figure-8 stroke that ends at rest (80 frames, 25 fps):
    the unlimited cubic-Hermite rule gave a negative step (−2.1e-6) at frame 75."""
    t = np.arange(10) / 25.0
    v = np.array([0.0363, 0.0239, 0.0138, 0.00632, 0.00162, 2.54e-6, 1.05e-5, 4.63e-5, 9.41e-5, 1.2e-4])
    h = step_lengths(t, v, 4)
    assert np.all(h >= 0)
    # bounded by the positivity-preserving limits: at least a quarter of the trapezoid
    trap = step_lengths(t, v, 2)
    assert np.all(h >= 0.25 * trap - 1e-18)


def test_step_lengths_limiter_keeps_minimum_jerk_exact_order():
    """Pure minimum-jerk speed 30u²(1−u)² (zero at both ends, quartic): the limited rule keeps
    fourth order (error ×~16 smaller for 2× the samples)."""
    errs = []
    for n in (41, 81):
        t = np.linspace(0.0, 1.0, n)
        v = 30 * t**2 * (1 - t) ** 2
        s = 10 * t**3 - 15 * t**4 + 6 * t**5
        errs.append(np.abs(step_lengths(t, v, 4) - np.diff(s)).max())
    assert errs[1] < errs[0] / 12
    assert errs[0] < 1e-6


def test_rest_speed_clipped_to_zero():
    t, _, obs = _hand("loop", 1, 90, 25.0)
    obs = np.vstack([np.repeat(obs[:1], 8, axis=0), obs])  # 8 frames at rest before the stroke
    t = np.arange(obs.shape[0]) / 25.0
    sig = describe(Trajectory(t, obs))
    v = clip_rest_speed(sig, sig.speed)
    rest = np.asarray(sig.speed) < sig.params["stop_speed"]
    assert rest[:6].all()
    assert np.all(v[rest] == 0) and np.array_equal(v[~rest], np.asarray(sig.speed)[~rest])
    rep = reproduce(sig)
    # the reproduced hand does not creep while at rest
    assert np.linalg.norm(rep.xyz[5] - rep.xyz[0]) < 1e-9 * _arc(rep.xyz)


def test_exact_zero_speed_at_rest_all_integrators():
    """An exact signature whose speed channel is 0 on its last 4 samples (the hand stopped):
    the steps between zero speeds are 0 and magnus4 does not divide by the stalled arc length
    (it raised ZeroDivisionError in its 5-point differences of κ_s over s)."""
    c = curves.viviani(n=120)
    sig = c.signature()
    v = np.array(sig.speed)
    v[-4:] = 0.0
    sig = sig.replace(speed=v)
    for integ in ("darboux", "magnus4", "euler"):
        rep = reproduce(sig, Variant(integrator=integ))
        assert np.all(np.isfinite(rep.xyz))
        assert np.linalg.norm(rep.xyz[-1] - rep.xyz[-4]) < 1e-9 * c.length


# --- describe → reproduce with the hand at rest -------------------------------------------------

@pytest.mark.parametrize("integrator", ["darboux", "magnus4"])
def test_issue_reproducer_hand_at_rest_25fps(integrator):
    """The reported case: figure-8, 3 s, one stroke, 80 frames at 25 fps (at rest from frame 75).
    Raised "negative step lengths"; now ≤ 1e-2 × arc length after rigid alignment (measured
    5.8e-3 darboux, 4.4e-3 magnus4: the turn of κ·h ≈ 0.9 rad per frame at the loops' tips and
    describe's speed error of 4 % bound it; exact κ, τ with describe's speed give 4.6e-3)."""
    t, xyz, obs = _hand("figure8", 1, 80, 25.0)
    rep = reproduce(describe(Trajectory(t, obs)), Variant(integrator=integrator))
    assert _kabsch_err(rep.xyz, xyz) < 1e-2 * _arc(xyz)


@pytest.mark.parametrize("shape,strokes", [("figure8", 1), ("figure8", 2), ("loop", 2), ("spiral", 2)])
def test_describe_reproduce_rest_and_mid_stop_50fps(shape, strokes):
    """Clean hand paths at rest at both ends (and stopping between two strokes), 50 fps:
    ≤ 5e-3 × arc length after a rigid alignment, both integrators (measured 1e-5 … 2.9e-3)."""
    t, xyz, obs = _hand(shape, strokes, 160, 50.0)
    sig = describe(Trajectory(t, obs))
    for integ in ("darboux", "magnus4"):
        rep = reproduce(sig, Variant(integrator=integ))
        assert _kabsch_err(rep.xyz, xyz) < 5e-3 * _arc(xyz), integ


def test_mid_stop_derivative_spikes_do_not_wreck_magnus4():
    """Spiral signed in two strokes at 25 fps: κ_s = κ̇/v of ~1e5 next to the stop made magnus4
    miss by 9e-2 × arc length; gated, 7.4e-4 (measured)."""
    t, xyz, obs = _hand("spiral", 2, 80, 25.0)
    rep = reproduce(describe(Trajectory(t, obs)), Variant(integrator="magnus4"))
    assert _kabsch_err(rep.xyz, xyz) < 5e-3 * _arc(xyz)


@pytest.mark.parametrize("make", [curves.viviani, curves.trefoil, curves.conical_helix])
def test_pure_minimum_jerk_curves_round_trip(make):
    """β = 1: zero speed at both ends (measured ≤ 4e-5 × arc length, aligned)."""
    c = make(n=150, beta=1.0)
    rep = reproduce(describe(c.trajectory))
    assert _kabsch_err(rep.xyz, c.xyz) < 5e-3 * c.length


def test_noisy_hand_at_rest_succeeds():
    """1 mm noise on the reported case: no error, finite, aligned error at the noise-limited level
    (measured 0.10 × arc length, 80 frames of a 0.7 m figure-8)."""
    t, xyz, obs = _hand("figure8", 1, 80, 25.0, noise=1e-3)
    rep = reproduce(describe(Trajectory(t, obs)))
    assert np.all(np.isfinite(rep.xyz))
    assert _kabsch_err(rep.xyz, xyz) < 0.11 * _arc(xyz)   # τ = 0 gives 0.139


# --- channel conditioning ----------------------------------------------------------------------

def test_fill_torsion_rule():
    s = np.arange(8.0)
    tau = np.array([np.nan, np.nan, 1.0, np.nan, np.nan, 4.0, np.nan, np.nan])
    out = fill_torsion(tau, s)
    assert np.allclose(out, [0, 0, 1, 2, 3, 4, 4, 4])
    assert np.array_equal(fill_torsion(np.full(4, np.nan), s[:4]), np.zeros(4))


def test_gate_derivative_drops_only_implausible_samples():
    s = np.linspace(0.0, 2.0, 41)
    c = np.sin(3 * s)
    cs = 3 * np.cos(3 * s)
    assert np.array_equal(gate_derivative(c, cs, s), cs)
    bad = cs.copy()
    bad[[5, 30]] = [4e3, -1e5]
    out = gate_derivative(c, bad, s)
    assert np.isnan(out[[5, 30]]).all()
    assert np.array_equal(np.delete(out, [5, 30]), np.delete(cs, [5, 30]))


def test_nan_torsion_interior_run_is_interpolated():
    """A helix signature with τ masked on an interior run (estimator noise floor): τ = 0 there
    turned the frame wrongly; interpolation gives the helix back."""
    c = curves.helix(n=120)
    sig = c.signature()
    tau = np.array(sig.tau)
    tau[50:62] = np.nan
    tau_s = np.array(sig.tau_s)
    tau_s[50:62] = np.nan
    rep = reproduce(sig.replace(tau=tau, tau_s=tau_s))
    assert np.abs(rep.xyz - c.xyz).max() < 1e-6 * c.length


# --- the CLI on describe output of noisy data with lost samples ---------------------------------

@pytest.fixture(scope="module")
def noisy_sigs(tmp_path_factory):
    d = tmp_path_factory.mktemp("robust")
    t, _, obs = _hand("loop", 2, 90, 25.0, noise=1e-3, seed=3)
    obs = obs.copy()
    obs[[20, 21, 50]] = np.nan  # short gaps (filled)
    obs[60:66] = np.nan  # a long gap (split)
    save_trajectory(Trajectory(t, obs), d / "traj.csv")
    # line – arc – line: τ NaN on both straight stretches
    n = 120
    line = np.zeros((n, 3))
    line[:40, 0] = np.arange(40) * 0.025
    a = np.linspace(0.0, np.pi / 2, 41)[1:]
    line[40:80] = np.column_stack([line[39, 0] + 0.3 * np.sin(a), 0.3 * (1 - np.cos(a)), 0.05 * a])
    dirn = np.array([0.0, 1.0, 0.05 / 0.3]) / np.linalg.norm([0.0, 1.0, 0.05 / 0.3])
    line[80:] = line[79] + np.outer(np.arange(1, 41) * 0.0125, dirn)
    save_trajectory(Trajectory(np.arange(n) / 25.0, line), d / "straight.csv")
    assert main(["describe", str(d / "traj.csv"), "-o", str(d / "sig.npz"), "--segments", "longest"]) == 0
    assert main(["describe", str(d / "straight.csv"), "-o", str(d / "straight.npz")]) == 0
    assert main(["describe", str(d / "straight.csv"), "-o", str(d / "straight_sig.csv")]) == 0
    (d / "gain.csv").write_text("t,gain\n-1,1\n1,2\n2,0.5\n5,1\n")
    return d


@pytest.mark.parametrize("name", ["sig.npz", "straight.npz", "straight_sig.csv"])
def test_cli_variants_on_measured_signatures(noisy_sigs, name, capsys):
    d = noisy_sigs
    sig = load_signature(d / name)
    if name.startswith("straight"):
        assert np.isnan(sig.tau).sum() > 40  # τ undefined on the straight stretches

    def run(tag, *opts):
        out = d / f"{name}.{tag}.csv"
        code = main(["reproduce", str(d / name), "-o", str(out), "--force", *map(str, opts)])
        assert code == 0, capsys.readouterr().err
        tr = load_trajectory(out)
        assert np.all(np.isfinite(tr.xyz)) and np.all(np.diff(tr.t) > 0)
        return tr

    full = run("full")
    m = len(full)
    length = _arc(full.xyz)
    k = 5
    assert _kabsch_err(run("sf", "--skip-first", k).xyz, full.xyz[k:]) < 1e-4 * length
    assert np.abs(run("sl", "--skip-last", k).xyz - full.xyz[:-k]).max() < 1e-4 * length
    assert np.abs(run("rev", "--reverse").xyz - full.xyz[::-1]).max() < 1e-9 * length
    rs = run("rs", "--resample-step", "0.5")
    assert len(rs) == 2 * m - 1 and abs(_arc(rs.xyz) / length - 1) < 5e-3
    both = run("combo", "--reverse", "--skip-first", "3", "--skip-last", "4", "--resample-step", "2",
               "--speed-profile", str(d / "gain.csv"))
    assert len(both) == (m - 8) // 2 + 1
    run("m4", "--integrator", "magnus4", "--reverse", "--skip-first", "2")
    run("eu", "--integrator", "euler", "--skip-last", "3", "--resample-step", "0.5")
    gain = run("gain", "--speed-gain", "3.2")
    scale = run("scale", "--scale", "3.2")
    assert np.abs(gain.xyz - scale.xyz).max() < 1e-9 * length * 3.2


def test_cli_noisy_gapped_round_trip(noisy_sigs):
    """describe --segments longest on noisy data with lost samples → reproduce: the longest
    segment comes back at the noise-limited level (aligned; measured 0.19 × arc length with the
    precision-weighted τ smoothing, 0.25 before it, when this was a strict xfail)."""
    d = noisy_sigs
    sig = load_signature(d / "sig.npz")
    _, xyz, _ = _hand("loop", 2, 90, 25.0)
    i0 = int(sig.params["source_start"])
    ref = xyz[i0:i0 + len(sig)]
    rep = reproduce_full(sig).trajectory
    assert _kabsch_err(rep.xyz, ref) < 0.2 * _arc(ref)
