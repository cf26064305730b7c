"""The staged pipeline: output-directory safety, the post-tracking chain on known curves, report.json,
and `trajsig run` / `trajsig view` end to end on a small synthetic stereo scene with known truth."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from trajsig.reproduce.variant import Variant
from trajsig.signature.curves import helix
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.signature_io import load_signature
from trajsig.signature.smoothing import MovingAverage
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory

from trajsig import pipeline as pl
from trajsig import rerun_log as rl
from trajsig.cli import main

# --- output directory safety -------------------------------------------------------------------


def test_staged_dir_appears_only_on_success(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pl.staged_output_dir(out) as tmp:
        (tmp / "a.txt").write_text("x")
        assert not out.exists()  # nothing visible while the run is going
    assert (out / "a.txt").read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging leftovers
    with pytest.raises(RuntimeError), pl.staged_output_dir(tmp_path / "failed") as tmp:
        (tmp / "half.txt").write_text("half")
        raise RuntimeError("stage failed")
    assert not (tmp_path / "failed").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_staged_dir_refuses_non_empty_without_force(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(ValueError, match="not empty; pass --force"), pl.staged_output_dir(out):
        pass
    assert (out / "old.txt").exists()
    with pl.staged_output_dir(out, force=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    # a failed forced run leaves the previous result in place
    with pytest.raises(KeyError), pl.staged_output_dir(out, force=True):
        raise KeyError("boom")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pl.staged_output_dir(empty) as tmp:  # an empty directory is fine
        (tmp / "x").write_text("1")
    assert (empty / "x").exists()


def test_output_dir_must_not_hold_inputs(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    video = out / "left.avi"
    video.write_bytes(b"0")
    with pytest.raises(ValueError, match="inside the output directory"):
        pl.check_output_dir(out, inputs=[video], force=True)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="not a directory"):
        pl.check_output_dir(f)


# --- the post-tracking chain on known curves ---------------------------------------------------


NO_SMOOTHING = pl.DEFAULT_DESCRIBE.replace(smooth=())

def _helix_traj(noise: float = 0.0, n: int = 120) -> tuple[Trajectory, np.ndarray]:
    c = helix(a=0.1, b=0.03, turns=1.2, n=n, duration=n / 25.0, beta=0.0)
    xyz = c.xyz + np.array([0.1, 0.0, 1.0])
    noisy = xyz + np.random.default_rng(3).normal(0.0, noise, xyz.shape)
    return Trajectory(c.t, noisy, {"frame": np.arange(n)}), xyz


def test_process_clean_helix_faithful_and_variants() -> None:
    traj, truth = _helix_traj()
    variants = {"faithful": Variant(), "scaled": Variant(scale=0.5), "reversed": Variant(reverse=True)}
    cfg = pl.PipelineConfig(describe=NO_SMOOTHING, variants=variants)
    res = pl.process_trajectory(traj, cfg)
    assert res.smoothed is traj
    f = res.variants["faithful"]
    d = np.linalg.norm(f.trajectory.xyz - truth, axis=1)
    assert d.max() < 1e-3  # describe -> reproduce gives back a clean curve (1 mm on 1.3 m)
    figs = f.figures
    assert figs["rms"] == pytest.approx(float(np.sqrt(np.mean(d**2))), rel=1e-6)
    assert figs["correspondence"] == "index" and figs["ubar"] < 0.1
    assert f.frames is not None and f.frames.shape == (len(traj), 3, 3)
    s = res.variants["scaled"]
    assert s.trajectory.arc_length() == pytest.approx(0.5 * f.trajectory.arc_length(), rel=1e-3)
    assert s.figures["align_scale"] == pytest.approx(2.0, rel=1e-2)  # the original is twice the copy
    assert s.figures["aligned_rms"] < 1e-3
    slow = pl.process_trajectory(traj, pl.PipelineConfig(describe=NO_SMOOTHING,
                                                         variants={"slow": Variant(resample_step=0.5)}))
    sv = slow.variants["slow"]
    assert len(sv.trajectory) == 2 * len(traj) - 1 and sv.figures["correspondence"] == "resampled index"
    assert sv.figures["aligned_rms"] < 1e-3  # linear re-interpolation of an exact reproduction
    r = res.variants["reversed"]
    np.testing.assert_allclose(r.trajectory.xyz[0], f.trajectory.xyz[-1], atol=1e-6)
    assert r.dtw_path is not None and r.dtw_path[0, 0] == len(traj) - 1 and r.dtw_path[-1, 0] == 0
    # compared with the original traversed backwards, sample by sample
    assert r.figures["correspondence"] == "index" and "rms" not in r.figures
    assert r.figures["aligned_rms"] < 1e-3 and r.figures["ubar"] < 0.1
    assert set(res.timings) == {"smooth", "describe", "reproduce", "compare"}


def test_gap_policies() -> None:
    traj, _ = _helix_traj(n=120)
    xyz = np.array(traj.xyz)
    xyz[80:86] = np.nan  # 6 lost samples > max_gap 3
    gappy = traj.with_xyz(xyz)
    with pytest.raises(ValueError):
        pl.describe_stage(gappy, DescribeOptions(gaps="fill"))
    sig = pl.describe_stage(gappy, DescribeOptions(gaps="longest"))
    assert len(sig) == 80 and sig.t[0] == traj.t[0] and sig.t[-1] == traj.t[79]
    cfg = pl.PipelineConfig(describe=pl.DEFAULT_DESCRIBE.replace(smooth=(MovingAverage(span=3),)))
    res = pl.process_trajectory(gappy, cfg)
    assert len(res.variants["faithful"].trajectory) == 80
    assert np.all(np.isnan(res.smoothed.xyz[80:86]))  # lost stays lost through smoothing


def test_failed_extra_variant_is_reported_not_fatal() -> None:
    traj, _ = _helix_traj()
    cfg = pl.PipelineConfig(describe=NO_SMOOTHING, variants={"faithful": Variant(),
                                                             "bad": Variant(skip_first=500)})
    res = pl.process_trajectory(traj, cfg)
    assert "bad" in res.failed and "bad" not in res.variants
    with pytest.raises(ValueError, match="variant 'bad'"):
        pl.process_trajectory(traj, pl.PipelineConfig(describe=NO_SMOOTHING,
                                                      variants={"bad": Variant(skip_first=500)}))


@pytest.mark.parametrize("kwargs, match", [
    ({"variants": {}}, "variant"), ({"variants": {"a": {}}}, "must be a Variant"),
    ({"variants": {"a b": Variant()}}, "variant name"),
    ({"describe": DescribeOptions(gaps="all")}, "gap policy"),
    ({"image_scale": 0.0}, "image_scale"), ({"max_frames": 0}, "max_frames"),
])
def test_bad_config(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        pl.PipelineConfig(**kwargs)


def test_report_json_is_strict_json(tmp_path: Path) -> None:
    rep = {"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": np.float32(2.5), "e": np.int64(3)},
           "f": np.array([1.0, np.nan])}
    pl.write_report(rep, tmp_path / "r.json")
    text = (tmp_path / "r.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text)
    assert back == {"a": None, "b": [1.0, None], "c": {"d": 2.5, "e": 3}, "f": [1.0, None]}


def test_error_stats_and_tracking_figures() -> None:
    st = pl.error_stats(np.array([3.0, np.nan, 4.0]))
    assert st["n"] == 2 and st["rms"] == pytest.approx(math.sqrt(12.5)) and st["max"] == 4.0
    assert pl.error_stats(np.array([np.nan]))["median"] is None
    xyz = np.zeros((10, 3))
    xyz[[2, 3, 7]] = np.nan
    tr = Trajectory(np.arange(10) / 25, xyz, {"reproj_err_px": np.arange(10.0)})
    f = pl.tracking_figures(tr)
    assert (f["frames_tracked"], f["frames_lost"], f["lost_runs"]) == (7, 3, 2)
    assert f["reproj_err_px"]["max"] == 9.0 and f["reproj_err_px"]["n"] == 7


# --- end to end on a synthetic stereo scene ----------------------------------------------------

N_FRAMES = 40


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict:
    from trajsig.calibration.rig_io import save_rig
    from trajsig.calibration.synthetic import make_tm765_rig
    from trajsig.capture.hand_scene import HandScene, SceneConfig
    from trajsig.capture.paths import HandPath

    from trajsig.demo import write_videos

    d = tmp_path_factory.mktemp("scene")
    rig = make_tm765_rig(seed=3)
    save_rig(rig, d / "rig.yaml")
    sc = HandScene(rig, SceneConfig(path=HandPath(shape="loop", duration=1.6, n_strokes=1),
                                    n_frames=N_FRAMES, occlusion=(25, 4), seed=3))
    left, right = write_videos(sc, d, 25.0)
    return {"dir": d, "rig": d / "rig.yaml", "left": left, "right": right, "truth": sc.truth}


@pytest.fixture(scope="module")
def run_out(scene: dict, tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("run") / "out"
    argv = ["run", "--left", str(scene["left"]), "--right", str(scene["right"]), "--rig", str(scene["rig"]),
            "--out", str(out), "--scale", "0.5"]
    rc = main(argv)
    assert rc == 0
    return {"out": out, "argv": argv}


def test_run_writes_every_output(run_out: dict, scene: dict) -> None:
    out = run_out["out"]
    names = sorted(p.name for p in out.iterdir())
    assert names == ["rep.csv", "rep_faithful.csv", "report.json", "run.rrd", "sig.npz", "smooth.csv",
                     "traj.csv"]
    traj = load_trajectory(out / "traj.csv")
    truth = scene["truth"]
    assert len(traj) == N_FRAMES
    assert np.all(np.isnan(traj.xyz[truth.hidden]))  # hidden frames are lost, never invented
    vis = ~truth.hidden
    err = np.linalg.norm(traj.xyz[vis] - truth.xyz[vis], axis=1)
    assert np.count_nonzero(np.isfinite(err)) >= 0.95 * np.count_nonzero(vis)
    assert np.sqrt(np.nanmean(err**2)) < 0.005  # 5 mm at 1 m (true rig, MJPG video)
    sig = load_signature(out / "sig.npz")
    rep = load_trajectory(out / "rep.csv")
    faithful = load_trajectory(out / "rep_faithful.csv")
    assert len(rep) == len(sig) == len(faithful)
    assert rep.arc_length() == pytest.approx(0.5 * faithful.arc_length(), rel=1e-3)  # --scale 0.5


def test_run_outputs_have_ordinary_permissions(run_out: dict) -> None:
    from trajsig.signature.atomic import current_umask

    mask = current_umask()
    out = run_out["out"]
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask
    for name in ("traj.csv", "sig.npz", "rep.csv", "report.json"):
        assert (out / name).stat().st_mode & 0o777 == 0o666 & ~mask, name


def test_run_report_figures(run_out: dict, scene: dict) -> None:
    rep = json.loads((run_out["out"] / "report.json").read_text())
    assert rep["schema"] == pl.REPORT_SCHEMA
    traj = load_trajectory(run_out["out"] / "traj.csv")
    tr = rep["tracking"]
    assert tr["frames_total"] == N_FRAMES and tr["frames_tracked"] == traj.n_valid
    assert tr["frames_lost"] == N_FRAMES - traj.n_valid and tr["lost_runs"] >= 1
    assert tr["segmentation"] == "colour" and tr["segmentation_reason"].startswith("auto: colour (")
    med = float(np.nanmedian(np.where(traj.valid, traj.columns["reproj_err_px"], np.nan)))
    assert tr["reproj_err_px"]["median"] == pytest.approx(med)
    assert tr["epipolar_err_px"]["median"] < 1.0
    assert list(rep["reproduction"]) == ["scale0p5", "faithful"]
    assert rep["reproduction"]["scale0p5"]["parameters"] == {"scale": 0.5}
    for v in rep["reproduction"].values():
        assert v["ubar"] is not None and v["ubar"] >= 0
        assert v["aligned_rms"] < 0.008   # the shape, to the tracking-noise level (mm on a ~25 cm sign)
    faithful = rep["reproduction"]["faithful"]
    assert faithful["rms"] < 1.2 * faithful["aligned_rms"] + 1e-3   # the fitted pose: no alignment needed
    assert rep["reproduction"]["scale0p5"]["align_scale"] == pytest.approx(2.0, rel=0.02)
    assert set(rep["timings_s"]) >= {"track", "smooth", "describe", "reproduce", "compare", "total"}
    assert rep["outputs"]["recording"] == "run.rrd"
    # the rig file names no unit: lengths are reported in "rig units", never labelled mm/m
    assert rep["signature"]["units"] == "rig units"
    from trajsig.signature.signature_io import load_signature

    assert load_signature(run_out["out"] / rep["outputs"]["signature"]).units == "rig units"
    rel = rep["signature"]["median_relative_se"]  # per channel, from the signature's standard errors
    assert set(rel) == {"kappa", "kappa_s", "tau", "tau_s", "speed"}
    assert 0 < rel["speed"] < rel["kappa"] < 1
    from trajsig.calibration.rig_io import load_rig

    assert rep["rig"]["baseline"] == pytest.approx(load_rig(scene["rig"]).baseline, rel=1e-9)


def test_run_recording_entities(run_out: dict) -> None:
    path = run_out["out"] / "run.rrd"
    res = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    s = rl.summarize_rrd(path)
    traj = load_trajectory(run_out["out"] / "traj.csv")
    sig = load_signature(run_out["out"] / "sig.npz")
    for view in rl.VIEWS:
        assert s[f"world/cam_{view}/image"].rows == N_FRAMES
        assert s[f"world/cam_{view}/image/window"].rows == N_FRAMES
        assert s[f"world/cam_{view}"].archetypes == {"Pinhole", "Transform3D"}
    assert s["world/trajectory/tracked"].rows == N_FRAMES
    assert s["world/trajectory/smoothed"].rows == N_FRAMES
    t, _ = rl.read_component(path, "world/trajectory/tracked/head", "Clear:is_recursive")
    assert list(t) == list(np.flatnonzero(~traj.valid))  # the head is cleared on lost frames
    for ch in ("kappa", "kappa_s", "tau", "tau_s", "speed"):
        assert s[f"signature/{ch}/tracked"].rows == len(sig)
        assert s[f"signature/{ch}/scale0p5"].rows > 0
    assert {"world/reproduction/scale0p5", "world/reproduction/faithful", "world/dtw/scale0p5/warping",
            "world/frenet/T", "errors/reproj_err_px", "report"} <= set(s)
    assert rl.blueprint_count(path) == 1


def test_run_refuses_existing_output(run_out: dict, capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(p.name for p in run_out["out"].iterdir())
    rc = main(run_out["argv"])
    err = capsys.readouterr().err
    assert rc == 1 and "not empty; pass --force" in err and err.count("\n") == 1
    assert sorted(p.name for p in run_out["out"].iterdir()) == before


@pytest.mark.parametrize("extra, match", [
    (["--roi-left", "1,2,30,30"], "both --roi-left and --roi-right"),
    (["--jpeg-quality", "0"], "jpeg-quality"),
    (["--image-scale", "2"], "image-scale"),
])
def test_run_bad_arguments(scene: dict, tmp_path: Path, extra: list[str], match: str,
                           capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "--left", str(scene["left"]), "--right", str(scene["right"]),
               "--rig", str(scene["rig"]), "--out", str(tmp_path / "o"), *extra])
    assert rc == 1 and match in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_run_bad_rig_file(scene: dict, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "rig.yaml"
    bad.write_text("not a rig\n")
    rc = main(["run", "--left", str(scene["left"]), "--right", str(scene["right"]), "--rig", str(bad),
               "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("trajsig run: error:") and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    rc = main(["run", "--left", str(tmp_path / "missing.avi"), "--right", str(scene["right"]), "--rig",
               str(scene["rig"]), "--out", str(tmp_path / "o")])
    assert rc == 1 and "missing.avi" in capsys.readouterr().err


def test_run_recording_elsewhere_and_no_rerun(scene: dict, tmp_path: Path) -> None:
    rrd = tmp_path / "recs" / "take1.rrd"
    base = ["run", "--left", str(scene["left"]), "--right", str(scene["right"]), "--rig", str(scene["rig"]),
            "--max-frames", "30"]
    assert main([*base, "--out", str(tmp_path / "a"), "--rrd", str(rrd)]) == 0
    assert rrd.is_file() and not (tmp_path / "a" / "run.rrd").exists()
    assert [p.name for p in rrd.parent.iterdir()] == ["take1.rrd"]  # no temporary file left
    assert rl.summarize_rrd(rrd)["world/cam_left/image"].rows == 30
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    assert rep["outputs"]["recording"] == str(rrd) and rep["tracking"]["frames_total"] == 30
    assert main([*base, "--out", str(tmp_path / "b"), "--rrd", str(rrd)]) == 1  # exists: needs --force
    assert not (tmp_path / "b").exists()
    assert main([*base, "--out", str(tmp_path / "c"), "--no-rerun"]) == 0
    assert not any(p.suffix == ".rrd" for p in (tmp_path / "c").iterdir())


# --- trajsig view ------------------------------------------------------------------------------


def test_view_summary_and_no_display(run_out: dict, capsys: pytest.CaptureFixture[str],
                                     monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    path = run_out["out"] / "run.rrd"
    assert main(["view", str(path), "--summary"]) == 0
    out = capsys.readouterr().out
    assert "world/cam_left/image" in out and "EncodedImage" in out and f"{N_FRAMES}" in out
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        assert main(["view", str(path)]) == 1
        err = capsys.readouterr().err
        assert "no display available" in err and "--web" in err
    not_rrd = tmp_path / "x.rrd"
    not_rrd.write_text("hello")
    assert main(["view", str(not_rrd)]) == 1
    assert "not a Rerun recording" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "none.rrd")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_view_web_serves_and_stops_cleanly(run_out: dict) -> None:
    """--web serves the viewer on 127.0.0.1; SIGTERM to trajsig stops the viewer processes too."""
    import signal
    import socket
    import time
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    exe = Path(sys.executable).parent / "trajsig"
    proc = subprocess.Popen([str(exe), "view", str(run_out["out"] / "run.rrd"), "--web", "--web-port",
                             str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        status = None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and status is None:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    status = r.status
            except OSError:
                time.sleep(0.5)
        assert status == 200
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
    time.sleep(0.5)
    with socket.socket() as s:  # nothing listens on the port any more: no viewer left behind
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is fine, a listener is not
        s.bind(("127.0.0.1", port))
