"""``trajsig calibrate``: real data end to end, videos, and every kind of bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.calibration.board import Board
from trajsig.calibration.rig_io import load_rig
from trajsig.calibration.synthetic import make_tm765_rig, render_board_views

from trajsig.cli import main

DATA = SHARED_DATA
REAL = DATA / "stereo" / "opencv_9x6"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason="shared data folder absent")


def _pairs(tmp: Path, n: int) -> tuple[Path, Path]:
    """Copy the first n real pairs into tmp/left, tmp/right."""
    left, right = tmp / "left", tmp / "right"
    left.mkdir()
    right.mkdir()
    for f in sorted((REAL / "left").glob("*.jpg"))[:n]:
        shutil.copy(f, left / f.name)
    for f in sorted((REAL / "right").glob("*.jpg"))[:n]:
        shutil.copy(f, right / f.name)
    return left, right


def _error(capsys, argv: list[str]) -> str:
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajsig calibrate: error: "), err
    return err[0]


@needs_real
def test_cli_real_set(tmp_path, capsys) -> None:
    out = tmp_path / "rig.yaml"
    argv = ["calibrate", "--left", str(REAL / "left"), "--right", str(REAL / "right"), "--board", "9x6",
            "-o", str(out), "--camera-info", str(tmp_path / "cam"), "--report", str(tmp_path / "rep.json")]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "13 of 13 pairs used" in text and "left01.jpg | right01.jpg" in text
    rig = load_rig(out)
    assert rig.rms <= 0.5 and 3.2 <= rig.baseline <= 3.5 and rig.square_size == 1.0
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["n_used"] == 13 and len(rep["views"]) == 13 and rep["rms_stereo_px"] == pytest.approx(rig.rms)
    assert "camera_matrix" in (tmp_path / "cam_left.yaml").read_text()
    # the JSON rig holds the same numbers
    assert main([*argv[:-6], "-o", str(tmp_path / "rig.json"), "--quiet"]) == 0
    np.testing.assert_allclose(load_rig(tmp_path / "rig.json").T, rig.T, rtol=1e-12)
    # an existing output is not overwritten without --force
    before = out.read_bytes()
    msg = _error(capsys, argv)
    assert "exists" in msg and out.read_bytes() == before


@needs_real
def test_cli_glob_source_and_square_size(tmp_path, capsys) -> None:
    out = tmp_path / "rig.json"
    assert main(["calibrate", "--left", str(REAL / "left" / "left0*.jpg"), "--right",
                 str(REAL / "right" / "right0*.jpg"), "--board", "9x6", "--square", "0.025",
                 "-o", str(out), "--quiet"]) == 0
    rig = load_rig(out)
    assert rig.square_size == 0.025 and 3.2 * 0.025 <= rig.baseline <= 3.5 * 0.025


@needs_real
def test_cli_different_numbers_of_images(tmp_path, capsys) -> None:
    left, right = _pairs(tmp_path, 5)
    next(iter(sorted(right.iterdir()))).unlink()
    msg = _error(capsys, ["calibrate", "--left", str(left), "--right", str(right), "--board", "9x6",
                          "-o", str(tmp_path / "rig.yaml")])
    assert "5 left images" in msg and "4 right images" in msg and str(right) in msg
    assert not (tmp_path / "rig.yaml").exists()


@needs_real
def test_cli_different_image_sizes(tmp_path, capsys) -> None:
    left, right = _pairs(tmp_path, 5)
    f = sorted(right.iterdir())[2]
    img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
    cv2.imwrite(str(f), cv2.resize(img, (320, 240)))
    msg = _error(capsys, ["calibrate", "--left", str(left), "--right", str(right), "--board", "9x6",
                          "-o", str(tmp_path / "rig.yaml"), "--quiet"])
    assert f.name in msg and "320x240" in msg and "640x480" in msg
    assert not (tmp_path / "rig.yaml").exists()


@needs_real
def test_cli_wrong_board_size(tmp_path, capsys) -> None:
    left, right = _pairs(tmp_path, 2)
    msg = _error(capsys, ["calibrate", "--left", str(left), "--right", str(right), "--board", "7x4",
                          "-o", str(tmp_path / "rig.yaml"), "--quiet"])
    assert "7x4" in msg and "not found in any" in msg and "left01.jpg" in msg
    assert not (tmp_path / "rig.yaml").exists()


def test_cli_board_never_found(tmp_path, capsys) -> None:
    for side in ("left", "right"):
        (tmp_path / side).mkdir()
        for k in range(3):
            cv2.imwrite(str(tmp_path / side / f"{k:02d}.png"), np.full((120, 160), 128 + k, np.uint8))
    msg = _error(capsys, ["calibrate", "--left", str(tmp_path / "left"), "--right", str(tmp_path / "right"),
                          "--board", "9x6", "-o", str(tmp_path / "rig.yaml"), "--quiet"])
    assert "not found in any of the 3 image pairs" in msg
    assert not (tmp_path / "rig.yaml").exists()


@needs_real
def test_cli_unreadable_image(tmp_path, capsys) -> None:
    left, right = _pairs(tmp_path, 4)
    bad = sorted(left.iterdir())[1]
    bad.write_bytes(b"\xff\xd8 this is not really a jpeg")
    msg = _error(capsys, ["calibrate", "--left", str(left), "--right", str(right), "--board", "9x6",
                          "-o", str(tmp_path / "rig.yaml"), "--quiet"])
    assert bad.name in msg and "unreadable" in msg
    assert not (tmp_path / "rig.yaml").exists()


def test_cli_bad_arguments(tmp_path, capsys) -> None:
    msg = _error(capsys, ["calibrate", "--left", str(tmp_path / "nope"), "--right", str(tmp_path),
                          "--board", "9x6", "-o", str(tmp_path / "rig.yaml")])
    assert "nope" in msg
    msg = _error(capsys, ["calibrate", "--left", str(tmp_path), "--right", str(tmp_path), "--board", "9x6",
                          "-o", str(tmp_path / "rig.txt")])
    assert ".yaml" in msg
    with pytest.raises(SystemExit) as e:
        main(["calibrate", "--left", "a", "--right", "b", "--board", "nine", "-o", "r.yaml"])
    assert e.value.code == 2


def test_cli_video_sources(tmp_path, capsys) -> None:
    """Two MJPG videos of synthetic renders, each view held for 2 frames: --every 2 uses each once."""
    rig = make_tm765_rig(seed=4, baseline=0.2)
    board = Board(9, 6, 0.04)
    views = render_board_views(rig, board, 7, seed=40, n_partial=1, supersample=2)
    paths = []
    for side in ("left", "right"):
        p = tmp_path / f"{side}.avi"
        vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (768, 576), False)
        if not vw.isOpened():
            pytest.skip("no MJPG video writer")
        for v in views:
            for _ in range(2):
                vw.write(getattr(v, side))
        vw.release()
        paths.append(p)
    out = tmp_path / "rig.yaml"
    assert main(["calibrate", "--left", str(paths[0]), "--right", str(paths[1]), "--board", "9x6",
                 "--square", "0.04", "--every", "2", "-o", str(out), "--min-views", "4"]) == 0
    text = capsys.readouterr().out
    assert "6 of 6 pairs used" in text and "#frame000000" in text
    est = load_rig(out)
    assert abs(est.baseline / rig.baseline - 1) < 0.02 and est.rms < 0.5
