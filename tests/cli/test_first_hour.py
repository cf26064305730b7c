"""What a new user hit in the first hour: messages for wrong inputs, integer CSV columns,
viewer error diagnosis and screenshot sizes, legible plot ranges, the 3-D eye."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, trajectory_csv_text

from trajsig import rerun_log as rl
from trajsig.cli import main
from trajsig.commands import view


def test_text_file_named_avi_is_not_a_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from trajsig.calibration.image_io import SourceError, probe_video
    from trajsig.calibration.rig import Camera, StereoRig
    from trajsig.calibration.rig_io import save_rig

    cam = Camera(np.array([[1000.0, 0, 383.5], [0, 1000.0, 287.5], [0, 0, 1]]), np.zeros(5), (768, 576))
    save_rig(StereoRig(cam, cam, np.eye(3), [-0.2, 0.0, 0.0]), tmp_path / "rig.yaml")
    text = "t,x,y,z\n" + "0.1,0.2,0.3,0.4\n" * 5000  # big enough for FFmpeg's raw-video guess
    for name in ("left.avi", "right.avi"):
        (tmp_path / name).write_text(text)
    rc = main(["track", "--left", str(tmp_path / "left.avi"), "--right", str(tmp_path / "right.avi"),
               "--rig", str(tmp_path / "rig.yaml"), "-o", str(tmp_path / "traj.csv")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert "left.avi: is not a video (it is a text file)" in err
    with pytest.raises(SourceError, match="is not a video"):
        probe_video(tmp_path / "right.avi")
    assert not (tmp_path / "traj.csv").exists()


def test_describe_a_video_says_not_a_trajectory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    vid = tmp_path / "left.avi"
    vid.write_bytes(b"RIFF\x00\x10\x00\x00AVI LIST" + bytes(range(256)) * 8)
    assert main(["describe", str(vid), "-o", str(tmp_path / "sig.npz")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("trajsig describe: error:") and "not a trajectory CSV/NPZ" in err
    assert "codec" not in err and not (tmp_path / "sig.npz").exists()


def test_integer_columns_written_as_integers(tmp_path: Path) -> None:
    n = 4
    traj = Trajectory(np.arange(n) / 25.0, np.ones((n, 3)),
                      {"frame": np.arange(n) + 118.0, "status": np.array([3.0, 0, 0, 1]),
                       "reproj_err_px": np.array([1.0, 0.5, 0.25, 2.0])})
    text = trajectory_csv_text(traj)
    rows = [r.split(",") for r in text.splitlines()]
    hdr = rows[0]
    assert [r[hdr.index("frame")] for r in rows[1:]] == ["118", "119", "120", "121"]
    assert [r[hdr.index("status")] for r in rows[1:]] == ["3", "0", "0", "1"]
    assert [r[hdr.index("reproj_err_px")] for r in rows[1:]] == ["1", "0.5", "0.25", "2"]
    p = tmp_path / "t.csv"
    p.write_text(text)
    np.testing.assert_array_equal(load_trajectory(p).columns["frame"], traj.columns["frame"])


def test_window_size_and_viewer_diagnosis() -> None:
    assert view.window_size("1600x1000") == (1600, 1000)
    for bad in ("1600", "axb", "10x10", "1600x0"):
        with pytest.raises(argparse.ArgumentTypeError):
            view.window_size(bad)
    log = "thread 'main' panicked at 'Failed to get render context'\n"
    assert "mesa-vulkan-drivers" in view.diagnose(log)
    msg = "Adapter does not support drawing to texture format R32Float"
    assert "mesa-vulkan-drivers" in view.diagnose(msg)
    assert view.diagnose("all fine") is None
    assert view.vulkan_driver_present({"VK_ICD_FILENAMES": "/x.json"})


def test_screenshot_without_vulkan_names_the_package(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    rrd = tmp_path / "x.rrd"
    with rl.RunLogger(rrd) as log:
        log.log_report({"a": 1})
    monkeypatch.setattr(view, "vulkan_driver_present", lambda env=None: False)
    assert main(["view", str(rrd), "--screenshot", str(tmp_path / "s.png")]) == 1
    err = capsys.readouterr().err
    assert "apt-get install mesa-vulkan-drivers" in err and err.count("\n") == 1
    assert not (tmp_path / "s.png").exists()


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e4, 1e4), st.floats(1e-3, 1e4))
def test_robust_range_has_two_decade_ticks(lo: float, span: float) -> None:
    v = np.linspace(lo, lo + span, 50)
    a, b = rl.robust_range(v)
    assert a <= np.percentile(v, 2) and b >= np.percentile(v, 98)
    step = 10.0 ** math.floor(math.log10(b - a))
    assert math.floor(b / step) - math.ceil(a / step) + 1 >= 2
    assert b - a < 3.5 * span + 1e-9  # widened at most by about one decade step


def test_eye_sees_both_cameras_and_the_path() -> None:
    th = np.linspace(0, 4 * np.pi, 100)
    xyz = np.column_stack([0.1 + 0.1 * np.cos(th), 0.1 * np.sin(th), np.full(100, 1.0)])
    cams = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]
    pos, target = (np.array(v) for v in rl.eye_for(Trajectory(np.arange(100) / 25, xyz), cams))
    fwd = (target - pos) / np.linalg.norm(target - pos)
    for p in [*cams, *xyz[::10]]:
        d = np.asarray(p) - pos
        ang = np.degrees(np.arccos(np.dot(d, fwd) / np.linalg.norm(d)))
        assert ang <= rl.HALF_FOV_DEG + 1e-6  # inside the field of view
    assert pos[2] < 0 and pos[1] < 0  # behind the cameras, above them (y down)
