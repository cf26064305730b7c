"""Ball tracking (``--target ball``) on the real BYU baseball-catcher rig (``../shared/data``).

Ground truth without a truth file: the pairs where the whole ball is inside both images were
labelled by looking at the frames (practice_pitch: pairs 0-33, the ball cut by the left border in
34-35; Ball8: pairs 21-29; SOURCE.txt's ranges are approximate), and a baseball's size gives an
independent depth, Z = f D / d.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.calibration.rig_io import load_rig
from trajsig.capture.ball import track_ball
from trajsig.capture.size_depth import size_depth, size_depth_summary
from trajsig.capture.sources import StereoSource, open_source
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.cli import main as cli

BYU = SHARED_DATA / "stereo_video" / "byu_baseball"
if not BYU.is_dir():
    from pathlib import Path

    BYU = Path("/work/shared/data/stereo_video/byu_baseball")
pytestmark = pytest.mark.skipif(not BYU.is_dir(), reason="../shared/data not present")

SEQ = {"ball": ("Ball8{}*.bmp", 30.0, set(range(21, 30))),
       "practice_pitch": ("1{}*.jpg", 60.0, set(range(0, 34)))}


@pytest.fixture(scope="module")
def rig_path(tmp_path_factory: pytest.TempPathFactory):
    par = BYU / "params"
    out = tmp_path_factory.mktemp("byu") / "given.yaml"
    assert cli(["rig", "--left-camera", str(par / "l_camera.yml"), "--right-camera",
                str(par / "r_camera.yml"), "--params", str(par / "cal_params.yml"), "--size", "640x480",
                "-o", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def tracks(rig_path):
    rig = load_rig(rig_path)
    out = {}
    for name, (pat, fps, _) in SEQ.items():
        src = StereoSource(open_source(str(BYU / name / pat.format("L")), fps),
                           open_source(str(BYU / name / pat.format("R")), fps))
        out[name] = track_ball(src, rig).trajectory
    return rig, out


def _tracked(tj) -> set[int]:
    return set(np.flatnonzero(np.all(np.isfinite(tj.xyz), axis=1)).tolist())


@pytest.mark.parametrize("name", sorted(SEQ))
def test_tracked_on_every_pair_in_both_views_and_nowhere_else(tracks, name: str) -> None:
    # Ball8 pairs 28-29 (the ball beside the person's head, then over the patterned shirt in the
    # left view) and practice_pitch pair 0 (the ball 6 px across, 7 grey levels) are found near the
    # track's prediction; practice_pitch 34-35 (ball cut by the image border) are not tracked
    _, tj = tracks
    assert _tracked(tj[name]) == SEQ[name][2]


@pytest.mark.parametrize("name", sorted(SEQ))
def test_track_is_smooth_and_epipolar(tracks, name: str) -> None:
    # a thrown ball follows a parabola in time: measured RMS residual 0.93 in (practice), 1.45 in
    # (Ball8); the faint first pair of practice_pitch is a few inches nearer than the second
    _, tj = tracks
    tjn = tj[name]
    ok = np.all(np.isfinite(tjn.xyz), axis=1)
    t, xyz = tjn.t[ok], tjn.xyz[ok]
    res = np.stack([xyz[:, i] - np.polyval(np.polyfit(t, xyz[:, i], 2), t) for i in range(3)])
    assert np.sqrt(np.mean(res ** 2)) < 2.0                      # inches; the ball is 2.9 in across
    assert np.mean(np.diff(xyz[:, 2]) < 0) >= 0.95              # it flies towards the rig
    # epipolar distance: median 2.3 px on Ball8 (its right camera moved by about 2.5 px after the
    # calibration, SOURCE.txt), about 1 px on practice_pitch; the largest (14.6 px, Ball8 pair 29) is
    # a 59 px ball found by its Hough circle, within that pair's gate 3 sigma + 0.5 r
    assert np.nanmedian(tjn.columns["epipolar_err_px"][ok]) < 3.0


@pytest.mark.parametrize("name", sorted(SEQ))
def test_size_depth_agreement_measured(tracks, name: str) -> None:
    # measured: median |Z_tri - Z_size| / Z_size 5.9 % (practice) and 3.9 % (Ball8), the size-based
    # depth larger: the ball images as if it were 2.73 / 2.82 in across (a baseball is 2.9)
    rig, tj = tracks
    s = size_depth_summary(size_depth(tj[name], rig, 2.9))
    assert s["median_abs_rel"] < 0.07
    assert -0.07 < s["median_rel"] < 0.0
    assert 2.65 < s["median_implied_diameter"] < 2.9
    # both cameras see about the same ball size (per view medians within 6 points of each other)
    assert abs(s["median_abs_rel_left"] - s["median_abs_rel_right"]) < 0.06


@pytest.mark.parametrize("name", [
    "ball",                                                      # measured 3.9 %
    pytest.param("practice_pitch", marks=pytest.mark.xfail(
        strict=True, reason="median 5.9 % (left view 8.4 %); a threshold-free blurred-disk fit puts "
        "the ball's image 13.7 % below a 2.9 in ball at Z_tri in both views, and the board checks Z_tri "
        "to 0.2 % (docs/capture.md, bench/results/byu_edge_fit.md)"))])
def test_size_depth_agreement_target(tracks, name: str) -> None:
    rig, tj = tracks
    assert size_depth_summary(size_depth(tj[name], rig, 2.9))["median_abs_rel"] <= 0.05


def test_cli_ball_target_writes_diameters(rig_path, tmp_path, capsys) -> None:
    out = tmp_path / "traj.csv"
    rc = cli(["track", "--target", "ball", "--ball-diameter", "2.9", "--left",
              str(BYU / "ball" / "Ball8L*.bmp"), "--right", str(BYU / "ball" / "Ball8R*.bmp"), "--rig",
              str(rig_path), "--fps", "30", "-o",
              str(out), "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "tracked 9 of 32 frames" in err and "depth from the ball's size" in err
    tj = load_trajectory(out)
    dl, dr = tj.columns["diameter_left"], tj.columns["diameter_right"]
    ok = tj.valid
    assert np.all(np.isfinite(dl[ok]) & np.isfinite(dr[ok])) and np.all(np.isnan(dl[~ok]))
    assert 10 < np.nanmin(dl) < np.nanmax(dl) < 60                # px; it grows as it approaches


def test_cli_ball_target_refuses_rois(rig_path, tmp_path, capsys) -> None:
    out = tmp_path / "traj.csv"
    rc = cli(["track", "--target", "ball", "--left", str(BYU / "ball" / "Ball8L*.bmp"), "--right",
              str(BYU / "ball" / "Ball8R*.bmp"), "--rig", str(rig_path), "-o", str(out),
              "--roi-left", "1,1,5,5", "--roi-right", "1,1,5,5"])
    assert rc != 0 and not out.exists()
    assert "trajsig track: error:" in capsys.readouterr().err


def test_run_ball_target_reports_the_size_depth_check(rig_path, tmp_path) -> None:
    out = tmp_path / "run"
    rc = cli(["run", "--target", "ball", "--ball-diameter", "2.9", "--left",
              str(BYU / "practice_pitch" / "1L*.jpg"), "--right", str(BYU / "practice_pitch" / "1R*.jpg"),
              "--rig", str(rig_path), "--fps", "60", "--out", str(out), "--no-rerun"])
    assert rc == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["tracking"]["frames_tracked"] == 34
    sd = rep["tracking"]["size_depth"]
    assert sd["n"] == 34 and 0.03 < sd["median_abs_rel"] < 0.08       # measured 5.9 %
    assert rep["settings"]["track_options"]["target"] == "ball"
