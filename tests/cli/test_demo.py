"""`trajsig demo` (quick size, same code path) checked stage by stage against its ground truth:
calibration against the true rig, 3-D tracking against the rendered hand path, the signature
against the truth's, and every reproduction variant against what it was asked to be."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from trajsig.calibration.rig_io import load_rig
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory_io import load_trajectory

from trajsig import rerun_log as rl
from trajsig.cli import main
from trajsig.demo import DemoConfig

CFG = DemoConfig.quick()
VARIANTS = ("scaled", "reversed", "partial", "slow", "moved")


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("demo")
    out = root / "demo"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--quick", "--out", str(out)])
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    rows = list(csv.DictReader((out / "truth" / "hand.csv").open()))
    truth = {
        "t": np.array([float(r["t"]) for r in rows]),
        "xyz": np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows]),
        "hidden": np.array([r["hidden"] == "1" for r in rows]),
    }
    return {"root": root, "out": out, "stdout": buf.getvalue(), "report": report, "truth": truth}


def test_demo_outputs_and_instructions(demo: dict) -> None:
    out = demo["out"]
    expected = {"calibration", "truth", "rig.yaml", "left.avi", "right.avi", "traj.csv", "smooth.csv",
                "sig.npz", "rep.csv", "report.json", "demo.rrd", *(f"rep_{v}.csv" for v in VARIANTS)}
    assert {p.name for p in out.iterdir()} == expected
    assert [p.name for p in demo["root"].iterdir()] == ["demo"]  # no staging directory left behind
    assert len(list((out / "calibration" / "left").glob("*.png"))) == CFG.board_views
    assert f"trajsig view {out}/demo.rrd" in demo["stdout"]
    assert "trajsig run --left" in demo["stdout"]


def test_calibration_against_true_rig(demo: dict) -> None:
    cal, true = load_rig(demo["out"] / "rig.yaml"), load_rig(demo["out"] / "truth" / "rig_true.yaml")
    for c, t in ((cal.left, true.left), (cal.right, true.right)):
        assert abs(c.fx / t.fx - 1) < 0.003 and abs(c.fy / t.fy - 1) < 0.003
        assert np.linalg.norm(c.principal_point - t.principal_point) < 3.0
    assert abs(cal.baseline / true.baseline - 1) < 0.005
    dR = cal.R @ true.R.T
    assert np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))) < 0.1
    rep = demo["report"]["calibration"]
    assert rep["rms_stereo_px"] < 0.3
    assert rep["views_used"] == CFG.board_views - CFG.board_partial  # the partial view is rejected
    assert rep["baseline_err_pct"] == pytest.approx(100 * abs(cal.baseline / true.baseline - 1), rel=1e-6)


def test_tracking_against_truth(demo: dict) -> None:
    traj = load_trajectory(demo["out"] / "traj.csv")
    truth = demo["truth"]
    frames = np.rint(traj.columns["frame"]).astype(int)
    assert list(frames) == list(range(CFG.n_frames))
    hidden = truth["hidden"][frames]
    assert int(hidden.sum()) == CFG.occlusion[1]
    assert np.all(np.isnan(traj.xyz[hidden]))  # occluded frames are lost, never invented
    vis = ~hidden
    assert np.count_nonzero(traj.valid & vis) >= 0.98 * np.count_nonzero(vis)
    err = np.linalg.norm(traj.xyz - truth["xyz"][frames], axis=1)[traj.valid]
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 0.003  # 3 mm at 1 m, calibrated (not true) rig, MJPG video
    gt = demo["report"]["ground_truth"]
    assert gt["tracking_3d_err_m"]["rms"] == pytest.approx(rms, rel=1e-9)
    assert gt["hidden_frames_lost"] is True
    smooth = load_trajectory(demo["out"] / "smooth.csv")
    e_s = np.linalg.norm(smooth.xyz - truth["xyz"][frames], axis=1)[smooth.valid]
    assert np.sqrt(np.mean(e_s**2)) < 1.1 * rms  # smoothing must not make it worse than tracking


def test_signature_against_truth(demo: dict) -> None:
    sig = load_signature(demo["out"] / "sig.npz")
    gt = demo["report"]["ground_truth"]["signature"]
    assert gt["samples_matched"] == len(sig)
    assert gt["kappa_rel_err_median"] < 0.2
    assert gt["speed_rel_err_median"] < 0.05
    # the longest segment before the occluder is described
    assert sig.t[0] == 0.0 and len(sig) == CFG.occlusion[0]
    # the truth's speed, by finite differences, against the signature's speed channel
    t, x = demo["truth"]["t"], demo["truth"]["xyz"]
    v = np.linalg.norm(np.gradient(x, t, axis=0), axis=1)
    k = np.searchsorted(t, sig.t)
    inner = slice(5, -5)
    rel = np.abs(sig.speed[inner] - v[k][inner]) / v[k][inner]
    assert np.median(rel) < 0.05


def test_reproductions_against_requests(demo: dict) -> None:
    """Each variant against what it asks for: shape after the best rigid/similarity motion."""
    out = demo["out"]
    rep = demo["report"]["reproduction"]
    sig = load_signature(out / "sig.npz")
    faithful = load_trajectory(out / "rep.csv")
    assert len(faithful) == len(sig)
    assert rep["faithful"]["aligned_rms"] < 0.008  # 8 mm on a 25 cm sign, tracked to ~1.3 mm
    for name in VARIANTS:
        assert rep[name]["aligned_rms"] < 0.008, name
        assert rep[name]["ubar"] < 1.5 * rep["faithful"]["ubar"] + 1e-3, name
    assert rep["partial"]["ubar"] < rep["faithful"]["ubar"]  # the noisy ends are skipped
    scaled = load_trajectory(out / "rep_scaled.csv")
    assert scaled.arc_length() == pytest.approx(0.5 * faithful.arc_length(), rel=1e-3)
    assert rep["scaled"]["align_scale"] == pytest.approx(2.0, rel=0.02)
    rev = load_trajectory(out / "rep_reversed.csv")
    np.testing.assert_allclose(rev.xyz[0], faithful.xyz[-1], atol=1e-6)
    assert len(load_trajectory(out / "rep_partial.csv")) == len(sig) - 40
    assert len(load_trajectory(out / "rep_slow.csv")) == 2 * len(sig) - 1
    moved = load_trajectory(out / "rep_moved.csv")
    np.testing.assert_allclose(moved.xyz[0], [0.45, -0.05, 1.2], atol=1e-9)


def test_faithful_reproduction_retraces_truth(demo: dict) -> None:
    """describe -> reproduce from the described (fitted) pose retraces the path without any
    alignment: the raw error is the shape error (measured 4.8 mm raw vs smooth.csv, 4.7 mm vs the
    truth; 148 mm from the estimator's Frenet pose)."""
    out = demo["out"]
    sig = load_signature(out / "sig.npz")
    assert sig.params["pose"] == "fitted"
    smooth = load_trajectory(out / "smooth.csv")
    faithful = load_trajectory(out / "rep.csv")
    d = np.linalg.norm(faithful.xyz - smooth.xyz[: len(sig)], axis=1)
    rms = float(np.sqrt(np.mean(d**2)))
    figs = demo["report"]["reproduction"]["faithful"]
    assert figs["rms"] == pytest.approx(rms, rel=1e-9)
    assert rms < 0.008 and figs["max"] < 0.012
    assert rms < 1.05 * figs["aligned_rms"] + 1e-4  # no rotation left for an alignment to remove
    truth_rms = demo["report"]["ground_truth"]["reproduction"]["faithful"]["rep_3d_err_m"]["rms"]
    assert truth_rms < 0.008


def test_demo_recording(demo: dict) -> None:
    path = demo["out"] / "demo.rrd"
    res = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert path.stat().st_size < 100e6
    s = rl.summarize_rrd(path)
    n = CFG.n_frames
    for view in rl.VIEWS:
        assert s[f"world/cam_{view}"].archetypes == {"Pinhole", "Transform3D"}
        assert s[f"world/cam_{view}/image"].rows == n
        assert "rerun.components.Blob" in s[f"world/cam_{view}/image"].component_types
        assert s[f"world/cam_{view}/image/window"].rows == n
    for ent in ("world/trajectory/tracked", "world/trajectory/smoothed", "world/trajectory/tracked/head"):
        assert s[ent].rows == n and s[ent].timelines == {"frame", "time"}
    for v in ("faithful", *VARIANTS):
        assert s[f"world/reproduction/{v}"].archetypes == {"LineStrips3D"}
        assert s[f"world/dtw/{v}/warping"].archetypes == {"LineStrips3D"}
    sig = load_signature(demo["out"] / "sig.npz")
    for ch in rl.SIGNATURE_CHANNELS:
        assert s[f"signature/{ch}/tracked"].rows == len(sig)
    assert s["world/frenet/T"].archetypes == {"Arrows3D"}
    assert rl.blueprint_count(path) == 1
    # the recorded tracked path is the trajectory file, with the occlusion as a gap
    _, rows = rl.read_component(path, "world/trajectory/tracked", "LineStrips3D:strips")
    strips = rows[-1]
    assert len(strips) == 2
    traj = load_trajectory(demo["out"] / "traj.csv")
    np.testing.assert_allclose(np.concatenate([np.array(p) for p in strips]), traj.xyz[traj.valid], atol=1e-6)
