"""``trajsig compare``: JSON contract, trajectories vs signatures, atomic path output, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature import curves
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

from trajsig.cli import main

DATA = SHARED_DATA
MSR = DATA / "trajectories" / "msr_action3d_real3d"


def run(capsys, *argv):
    capsys.readouterr()  # drop what earlier commands (e.g. trajsig reproduce) printed
    code = main(["compare", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.fixture(scope="module")
def sigs(tmp_path_factory):
    d = tmp_path_factory.mktemp("sigs")
    ref = curves.conical_helix(n=150, beta=0.0).signature()
    save_signature(ref, d / "ref.npz")
    save_signature(curves.conical_helix(n=110, beta=0.9).signature(), d / "warped.csv")
    save_signature(curves.viviani(n=150).signature(), d / "other.npz")
    return d


def test_signatures_json(sigs, capsys):
    code, out, _ = run(capsys, sigs / "ref.npz", sigs / "warped.csv", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["kind"] == "signature"
    assert d["ubar"] == pytest.approx(2 * d["u"] / (150 + 110))
    assert (d["P"], d["Q"], d["n_a"], d["n_b"]) == (150, 110, 150, 110)
    assert d["path_length"] >= 150 and d["ubar"] < 0.3
    code, out, _ = run(capsys, sigs / "ref.npz", sigs / "other.npz", "--json", "--step", "symmetric1")
    assert json.loads(out)["ubar"] > 5.0
    code, out, _ = run(capsys, sigs / "ref.npz", sigs / "ref.npz", "--json", "--window", "10%")
    assert json.loads(out)["u"] == 0.0 and json.loads(out)["window"] == 15


def test_text_output_and_path_file(sigs, capsys, tmp_path):
    out_csv = tmp_path / "path.csv"
    code, out, _ = run(capsys, sigs / "ref.npz", sigs / "warped.csv", "--path-out", out_csv)
    assert code == 0 and "ubar" in out
    rows = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    assert rows[0, :2].tolist() == [0, 0] and rows[-1, :2].tolist() == [149, 109]
    assert np.all(np.diff(rows[:, :2], axis=0) >= 0)
    code, _, err = run(capsys, sigs / "ref.npz", sigs / "warped.csv", "--path-out", out_csv)
    assert code == 1 and "exists" in err and "--force" in err
    code, _, _ = run(capsys, sigs / "ref.npz", sigs / "warped.csv", "--path-out", out_csv, "--force")
    assert code == 0
    code, _, err = run(capsys, sigs / "ref.npz", sigs / "warped.csv", "--path-out", sigs / "ref.npz",
                       "--force")
    assert code == 1 and "also an input" in err


def test_trajectories_rms_after_rigid_motion(capsys, tmp_path):
    c = curves.trefoil(n=160, beta=0.5)
    save_trajectory(c.trajectory, tmp_path / "a.csv")
    moved = c.trajectory.transformed(rotation(3), [0.5, -1.0, 2.0])
    save_trajectory(moved, tmp_path / "b.npz")
    code, out, _ = run(capsys, tmp_path / "a.csv", tmp_path / "b.npz", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["kind"] == "trajectory" and d["correspondence"] == "index"
    assert d["rms"] < 1e-9 and d["max"] < 1e-9
    assert d["ubar"] < 1e-6  # same curve, same sampling: identical signatures up to rounding
    # a noisy copy: rms reflects the noise (σ = 1e-3 per axis → ≈ 1.7e-3)
    noisy = c.xyz + np.random.default_rng(0).normal(scale=1e-3, size=c.xyz.shape)
    save_trajectory(Trajectory(c.t, noisy), tmp_path / "n.csv")
    d = json.loads(run(capsys, tmp_path / "a.csv", tmp_path / "n.csv", "--json")[1])
    assert d["rms"] == pytest.approx(1e-3 * np.sqrt(3), rel=0.15)


def test_trajectories_of_different_length(capsys, tmp_path):
    c = curves.viviani(n=150, beta=0.3)
    save_trajectory(c.trajectory, tmp_path / "a.csv")
    part = c.trajectory.slice(10, 140).transformed(rotation(5), [1.0, 2.0, 3.0])
    save_trajectory(part, tmp_path / "b.csv")
    d = json.loads(run(capsys, tmp_path / "a.csv", tmp_path / "b.csv", "--json")[1])
    assert d["correspondence"] == "time" and d["n_pairs"] == 130 and d["rms"] < 1e-9
    full = json.loads(run(capsys, tmp_path / "a.csv", tmp_path / "b.csv", "--json",
                          "--correspondence", "dtw")[1])
    assert full["correspondence"] == "dtw"
    # b is part of a: subsequence DTW finds where, and the path pairs match positions closely
    sub = json.loads(run(capsys, tmp_path / "b.csv", tmp_path / "a.csv", "--json", "--open-begin",
                         "--open-end")[1])
    assert sub["correspondence"] == "dtw"
    assert abs(sub["b_start"] - 10) <= 2 and abs(sub["b_end"] - 139) <= 2
    assert sub["ubar"] < 0.2 * full["ubar"]
    assert sub["rms"] < 0.2 * full["rms"] and sub["rms"] < 0.005 * c.length


@pytest.mark.skipif(not MSR.is_dir(), reason="shared real data not present")
def test_real_kinect_hand_trajectories(capsys, tmp_path):
    """MSR Action3D right hand (joint 12): the same recording against a moved copy, and two
    different recordings; the DTW and alignment numbers come out finite and ordered."""
    xyz = np.loadtxt(MSR / "a09_s01_e01_skeleton3D.txt").reshape(-1, 20, 4)[:, 11, :3]
    other = np.loadtxt(MSR / "a01_s02_e01_skeleton3D.txt").reshape(-1, 20, 4)[:, 11, :3]
    a = Trajectory.from_positions(xyz, 15.0)
    save_trajectory(a, tmp_path / "a.csv")
    save_trajectory(a.transformed(rotation(1), [0.1, 0.2, 0.3]), tmp_path / "moved.csv")
    save_trajectory(Trajectory.from_positions(other, 15.0), tmp_path / "o.csv")
    same = json.loads(run(capsys, tmp_path / "a.csv", tmp_path / "moved.csv", "--json")[1])
    diff = json.loads(run(capsys, tmp_path / "a.csv", tmp_path / "o.csv", "--json")[1])
    assert same["rms"] < 1e-9 and same["ubar"] < 1e-3
    assert diff["rms"] > 0.01 and diff["ubar"] > 100 * same["ubar"]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD = {
    "nonnumeric.csv": "t,x,y,z\n0,1,2,3\n0.1,abc,2,3\n",
    "headerless.csv": "0,1,2,3\n0.1,1,2,3\n",
    "missing.csv": "t,x,y\n0,1,2\n0.1,1,2\n",
    "nonincreasing.csv": "t,x,y,z\n" + "".join(f"{t},{t},{t * t},1\n" for t in [0, 1, 2, 2, 3, 4, 5, 6]),
    "allnan.csv": "t,x,y,z\n" + "".join(f"{t},,,\n" for t in range(10)),
    "short.csv": "t,x,y,z\n" + "".join(f"{t},{t},{t * t},{t ** 3}\n" for t in range(6)),
    # no stretch between long gaps has the 7 samples a signature needs
    "longgap.csv": "t,x,y,z\n" + "".join(f"{t},{t},{t * t},{t ** 3}\n" if t % 10 < 5 else f"{t},,,\n"
                                          for t in range(30)),
    "broken.npz": "PK\x03\x04 this is not a zip archive",
    "sig_nonnumeric.csv": "t,kappa,kappa_s,tau,tau_s\n0,1,0,x,0\n",
    "sig_missing.csv": "t,kappa,tau\n0,1,0\n",
    "sig_allnan.csv": "t,kappa,kappa_s,tau,tau_s\n0,,,,\n1,,,,\n",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_one_line_error_no_output(name, capsys, tmp_path):
    good = tmp_path / "good.csv"
    if name.startswith("sig"):
        save_signature(curves.helix(n=30).signature(), good)
    else:
        save_trajectory(curves.helix(n=30).trajectory, good)
    bad = _write(tmp_path / name, BAD[name])
    out = tmp_path / "path.csv"
    for argv in ((bad, good), (good, bad)):
        code, stdout, err = run(capsys, *argv, "--json", "--path-out", out)
        assert code == 1, (name, stdout, err)
        assert err.startswith("trajsig compare: error: ") and err.count("\n") == 1
        assert name in err
        assert not out.exists()


def test_mixed_kinds_and_missing_file(sigs, capsys, tmp_path):
    save_trajectory(curves.helix(n=30).trajectory, tmp_path / "t.csv")
    code, _, err = run(capsys, sigs / "ref.npz", tmp_path / "t.csv")
    assert code == 1 and "same kind" in err
    code, _, err = run(capsys, tmp_path / "nope.csv", tmp_path / "t.csv")
    assert code == 1 and "no such file" in err


def test_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["compare", "--help"])
    assert e.value.code == 0
    assert "ubar" in capsys.readouterr().out


def test_stop_samples_are_left_out_of_the_dtw():
    """Samples with all four channels NaN (stops) do not enter the DTW; P, Q count the rest and
    the path still indexes the original samples."""
    from trajsig.signature.matching.compare import compare_signatures

    sig = curves.helix(n=60).signature()
    vals = {c: getattr(sig, c).copy() for c in ("kappa", "kappa_s", "tau", "tau_s")}
    for v in vals.values():
        v[20:25] = np.nan
    holed = sig.replace(**vals)
    res = compare_signatures(holed, sig)
    assert (res.p, res.q, res.n_a, res.n_b) == (55, 60, 60, 60)
    assert res.ubar == pytest.approx(2 * res.u / 115)
    assert not np.isin(res.path[:, 0], np.arange(20, 25)).any()
    assert res.u == pytest.approx(0.0, abs=1e-9)  # the rest matches exactly


def test_scaled_copy_matches_with_similarity_alignment(capsys, tmp_path):
    """A copy 2.5× larger, rotated and moved: the arc-length-normalised signatures match (ū ≈ 0)
    and a similarity alignment recovers the scale exactly; a rigid one cannot."""
    c = curves.conical_helix(n=140, beta=0.4)
    save_trajectory(c.trajectory, tmp_path / "a.csv")
    big = Trajectory(c.t, 2.5 * c.xyz @ rotation(9).T + [3.0, 0.0, -1.0])
    save_trajectory(big, tmp_path / "big.csv")
    sim = json.loads(run(capsys, tmp_path / "big.csv", tmp_path / "a.csv", "--json", "--align-scale")[1])
    rigid = json.loads(run(capsys, tmp_path / "big.csv", tmp_path / "a.csv", "--json")[1])
    assert sim["align_scale"] == pytest.approx(2.5, rel=1e-9) and sim["rms"] < 1e-9
    assert rigid["align_scale"] == 1.0 and rigid["rms"] > 0.1
    assert sim["ubar"] < 1e-3 and sim["ubar"] == rigid["ubar"]
    fixed = json.loads(run(capsys, tmp_path / "big.csv", tmp_path / "a.csv", "--json", "--length", "none")[1])
    assert fixed["ubar"] > 100 * sim["ubar"]  # without length normalisation size matters


def _reproduce(tmp_path, sig_file, out_name, *extra):
    out = tmp_path / out_name
    assert main(["reproduce", str(sig_file), "-o", str(out), *map(str, extra)]) == 0
    return out


def test_reproduction_metrics_through_compare(capsys, tmp_path):
    """Issue 3 metrics via ``trajsig compare``: arc_length_ratio (B over A) and, for a
    ``trajsig reproduce`` output, frame_orth_err from its column (reproduce.metrics)."""
    c = curves.brief_curve(n=150, beta=0.7)
    save_trajectory(c.trajectory, tmp_path / "orig.csv")
    save_signature(c.signature(), tmp_path / "sig.npz")
    rep = _reproduce(tmp_path, tmp_path / "sig.npz", "rep.csv")
    d = json.loads(run(capsys, tmp_path / "orig.csv", rep, "--json")[1])
    assert d["correspondence"] == "index" and d["max"] < 2e-4 * c.length
    assert d["arc_length_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert 0 <= d["frame_orth_err"] < 1e-12  # darboux frames are exact rotations
    # the paper's Euler keeps only per-vector normalised frames (Eq. 9): visibly non-orthogonal
    eul = _reproduce(tmp_path, tmp_path / "sig.npz", "eul.csv", "--integrator", "euler")
    d_e = json.loads(run(capsys, tmp_path / "orig.csv", eul, "--json")[1])
    assert d_e["frame_orth_err"] > 1e-4 and d_e["max"] > 10 * d["max"]
    # scaled by 1.7 about the start: the arc length scales by 1.7
    big = _reproduce(tmp_path, tmp_path / "sig.npz", "big.csv", "--scale", "1.7")
    d_b = json.loads(run(capsys, tmp_path / "orig.csv", big, "--json")[1])
    assert d_b["arc_length_ratio"] == pytest.approx(1.7, rel=1e-6)
    # skip the first 30 samples: B is measured against the stretch of A it reproduces (time
    # pairing), not against all of A
    part = _reproduce(tmp_path, tmp_path / "sig.npz", "part.csv", "--skip-first", "30")
    d_p = json.loads(run(capsys, tmp_path / "orig.csv", part, "--json")[1])
    assert d_p["correspondence"] == "time" and d_p["n_pairs"] == 120
    assert d_p["arc_length_ratio"] == pytest.approx(1.0, abs=1e-6)
    whole = c.trajectory.slice(30, 150).arc_length() / c.trajectory.arc_length()
    assert whole < 0.95  # so a plain length ratio would have been visibly off
    # text output shows both; two plain trajectories carry no frame_orth_err
    text = run(capsys, tmp_path / "orig.csv", rep)[1]
    assert "arc_length_ratio 1" in text and "frame_orth_err" in text
    plain = json.loads(run(capsys, tmp_path / "orig.csv", tmp_path / "orig.csv", "--json")[1])
    assert plain["arc_length_ratio"] == 1.0 and "frame_orth_err" not in plain
    # signatures have no positions: neither key appears
    sig_d = json.loads(run(capsys, tmp_path / "sig.npz", tmp_path / "sig.npz", "--json")[1])
    assert "arc_length_ratio" not in sig_d and "frame_orth_err" not in sig_d


def test_trajectory_with_a_long_tracking_gap_is_compared_on_its_longest_stretch(tmp_path, capsys):
    c = curves.conical_helix(n=160)
    lost = c.xyz.copy()
    lost[120:130] = np.nan  # 10 lost frames: longer than max_gap, the tail is a separate stretch
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    save_trajectory(c.trajectory, a)
    save_trajectory(Trajectory(c.t, lost), b)
    code, out, err = run(capsys, a, b, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["rms"] < 1e-9          # the samples both have are the same points
    # the gapped one is described on samples 0..119 only: the DTW matches 120 against 160
    assert res["path_length"] >= 160
    assert res["ubar"] > 0
