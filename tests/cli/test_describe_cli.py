"""``trajsig smooth`` and ``trajsig describe``: outputs, one-line errors, no partial files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature import curves
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

from trajsig.cli import main

DATA = SHARED_DATA


@pytest.fixture()
def traj_csv(tmp_path: Path) -> Path:
    p = tmp_path / "traj.csv"
    save_trajectory(curves.viviani(n=150).trajectory, p)
    return p


def test_describe_npz_round_trip(traj_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "sig.npz"
    assert main(["describe", str(traj_csv), "-o", str(out)]) == 0
    sig = load_signature(out)
    c = curves.viviani(n=150)
    assert sig.estimator == "polyfit" and len(sig) == 150
    assert np.median(np.abs(sig.kappa - c.kappa)) < 1e-5
    # default pose: fitted to the whole curve (absorbs the integrator's ~1e-6 L error)
    assert sig.params["pose"] == "fitted" and sig.params["pose_rms"] < 1e-5 * c.length
    np.testing.assert_allclose(sig.start, c.xyz[0], atol=1e-5 * c.length)
    np.testing.assert_allclose(sig.frame, c.frames()[0], atol=1e-4)
    np.testing.assert_allclose(sig.extras["frenet_start"], c.xyz[0], atol=1e-8)
    assert main(["describe", str(traj_csv), "-o", str(out)]) == 1  # exists, no --force
    assert main(["describe", str(traj_csv), "-o", str(out), "--force", "--pose", "frenet"]) == 0
    raw = load_signature(out)
    assert raw.params["pose"] == "frenet" and "frenet_frame" not in raw.extras
    np.testing.assert_allclose(raw.start, c.xyz[0], atol=1e-8)
    np.testing.assert_allclose(raw.frame, c.frames()[0], atol=1e-4)
    assert main(["describe", str(traj_csv), "-o", str(out), "--force", "--estimator", "joint"]) == 0
    assert load_signature(out).lost_start == 3


def test_describe_units_are_stored_in_the_npz(traj_csv: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "sig.npz"
    assert main(["describe", str(traj_csv), "-o", str(out)]) == 0
    default = load_signature(out)
    assert default.units == "m"  # the contract's default
    assert main(["describe", str(traj_csv), "-o", str(out), "--force", "--units", "rig units"]) == 0
    sig = load_signature(out)
    assert sig.units == "rig units"
    np.testing.assert_array_equal(sig.kappa, default.kappa)  # a label: the values stay
    for bad in ("", "a\nb", "x" * 33):
        with pytest.raises(SystemExit) as e:
            main(["describe", str(traj_csv), "-o", str(tmp_path / "bad.npz"), "--units", bad])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert err.startswith("trajsig describe: error: argument --units")
    assert not (tmp_path / "bad.npz").exists()


def test_describe_csv_with_smoothing(traj_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "sig.csv"
    assert main(["describe", str(traj_csv), "-o", str(out), "--smooth", "wavelet", "--levels", "3-5",
                 "--keep-finest"]) == 0
    sig = load_signature(out)
    assert sig.speed is not None and "edge" in sig.flags


def test_smooth_command(traj_csv: Path, tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    assert main(["smooth", str(traj_csv), "-o", str(out), "--method", "moving-average",
                 "--method", "wavelet", "--span", "5"]) == 0
    a, b = load_trajectory(traj_csv), load_trajectory(out)
    assert len(a) == len(b) and np.max(np.abs(a.xyz - b.xyz)) < 1e-2
    assert main(["smooth", str(traj_csv), "-o", str(traj_csv), "--method", "wavelet", "--force"]) == 1


def test_segments_written_separately(tmp_path: Path) -> None:
    c = curves.helix(n=150)
    xyz = np.array(c.xyz)
    xyz[70:80] = np.nan
    src = tmp_path / "gap.csv"
    save_trajectory(Trajectory(c.t, xyz), src)
    assert main(["describe", str(src), "-o", str(tmp_path / "g.npz")]) == 0
    assert len(load_signature(tmp_path / "g.seg0.npz")) == 70
    assert load_signature(tmp_path / "g.seg1.npz").params["source_start"] == 80
    assert main(["describe", str(src), "-o", str(tmp_path / "l.npz"), "--segments", "longest"]) == 0


BAD = {
    "nonnumeric.csv": "t,x,y,z\n0,1,2,abc\n",
    "noheader.csv": "0,1,2,3\n1,2,3,4\n",
    "missing.csv": "t,x,y\n0,1,2\n",
    "nonincreasing.csv": "t,x,y,z\n" + "".join(f"{t},{t},0,0\n" for t in [0, 1, 1, 2, 3, 4, 5, 6]),
    "allnan.csv": "t,x,y,z\n" + "".join(f"{k},,,\n" for k in range(10)),
    "short.csv": "t,x,y,z\n" + "".join(f"{k},{k},{k * k},0\n" for k in range(6)),
    "bad.npz": "this is not a zip file",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_one_line_error_no_output(name: str, tmp_path: Path, capsys) -> None:
    src = tmp_path / name
    src.write_text(BAD[name])
    for cmd in (["describe", str(src), "-o", str(tmp_path / "o.npz")],
                ["smooth", str(src), "-o", str(tmp_path / "o.csv"), "--method", "wavelet"]):
        if name == "short.csv" and cmd[0] == "smooth":
            continue  # smoothing 6 samples is fine
        assert main(cmd) == 1
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"trajsig {cmd[0]}: error: ") and "\n" not in err
    assert not (tmp_path / "o.npz").exists() and not (tmp_path / "o.csv").exists()
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_help(capsys) -> None:
    for cmd in ("smooth", "describe"):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        assert "usage: trajsig " + cmd in capsys.readouterr().out


@pytest.mark.skipif(not (DATA / "trajectories" / "msr_action3d_real3d").is_dir(), reason="no shared data")
def test_real_msr_hand_trajectory() -> None:
    """MSR Action3D 'draw circle' right hand (row 11 of each 20-row frame), 15 fps, metres."""
    from trajsig.signature.estimation.describe import describe

    files = sorted((DATA / "trajectories" / "msr_action3d_real3d").glob("a09_s0*_e0*_skeleton3D.txt"))
    files = [f for f in files if f.stat().st_size > 0]
    assert files
    arr = np.loadtxt(files[0])
    if not np.any(arr):
        pytest.skip("all-zero file")
    hand = arr.reshape(-1, 20, 4)[:, 11, :3]
    tr = Trajectory(np.arange(len(hand)) / 15.0, hand)
    sig = describe(tr)
    sigma = sig.params["noise_sigma"]
    assert 1e-5 < sigma < 5e-2  # real sensor noise, metres
    assert np.all(np.isfinite(sig.speed)) and np.nanmedian(sig.speed) < 5.0  # a hand, not a jet
    # a circle drawn in the air: median curvature of the order of 1 / (hand-circle radius ≈ 0.1-0.5 m)
    assert 0.5 < np.nanmedian(sig.kappa) < 50


def test_describe_then_reproduce_gives_back_noisy_original(tmp_path: Path) -> None:
    """The CLI default (fitted pose) retraces a noisy recording without alignment; the Frenet
    pose does not (measured rms / L: 9.2e-4 fitted vs 0.30 Frenet on this helix)."""
    c = curves.helix(n=150)
    rng = np.random.default_rng(1)
    noisy = c.xyz + rng.normal(0, 1e-3 * np.ptp(c.xyz, axis=0).max(), c.xyz.shape)
    src = tmp_path / "noisy.csv"
    save_trajectory(Trajectory(c.t, noisy), src)
    errs = {}
    for pose in ("fitted", "frenet"):
        sig, rep = tmp_path / f"{pose}.npz", tmp_path / f"{pose}.csv"
        assert main(["describe", str(src), "-o", str(sig), "--pose", pose]) == 0
        assert main(["reproduce", str(sig), "-o", str(rep)]) == 0
        back = load_trajectory(rep)
        errs[pose] = float(np.sqrt(np.mean(np.sum((back.xyz - c.xyz) ** 2, axis=1)))) / c.length
    assert errs["fitted"] < 5e-3 and errs["fitted"] < 0.1 * errs["frenet"]
