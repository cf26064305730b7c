"""datasets/make_scenes.py: every manifest row builds its scene (old hand scenes and the forearm
scenes), and a forearm scene is written with its truth, per-view visibility and readable videos."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from repo_paths import REPO_ROOT
from trajsig.calibration.rig_io import load_rig
from trajsig.capture.arm_scene import ArmScene
from trajsig.capture.hand_scene import HandScene
from trajsig.capture.sources import open_source

_spec = importlib.util.spec_from_file_location("make_scenes", REPO_ROOT / "datasets" / "make_scenes.py")
ms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ms)
ROWS = ms.read_manifest()


def test_manifest_keeps_the_old_scenes_and_adds_forearm_ones() -> None:
    kinds = {r["name"]: r["kind"] for r in ROWS}
    assert {"colour_figure8", "colour_loop_occluded", "colour_s_blur", "mono_figure8", "mono_w"} <= {
        n for n, k in kinds.items() if k == "hand"}
    arms = [r for r in ROWS if r["kind"] == "arm"]
    assert {r["monochrome"] for r in arms} == {"0", "1"} and any(r["skin_room"] == "1" for r in arms)
    for r in [ROWS[0], *arms]:
        sc = ms.scene_from_row(r)
        assert isinstance(sc, ArmScene) == (r["kind"] == "arm") and isinstance(sc, HandScene)
        if r["kind"] == "arm":
            axis_r = sc.rig.R.T @ np.array([0.0, 0.0, 1.0])
            assert np.degrees(np.arccos(axis_r[2])) == pytest.approx(float(r["rig_angle_deg"]), abs=1e-9)
            assert sc.cameras[0].image_size == (720, 720)


def test_forearm_scene_written_as_mp4(tmp_path: Path) -> None:
    row = dict(next(r for r in ROWS if r["name"] == "arm_skin_room_late"), n_frames="3",
               occlusion_start="")
    sc = ms.scene_from_row(row)
    ms.write_scene(sc, tmp_path, "mp4")
    vis = list(csv.DictReader((tmp_path / "visible.csv").open()))
    assert [int(v["frame"]) for v in vis] == [0, 1, 2]
    # late entry: the palm is in the left view, not yet in the right one
    assert all(v["visible_left"] == "1" and v["visible_right"] == "0" for v in vis)
    truth = list(csv.DictReader((tmp_path / "truth.csv").open()))
    xyz = np.array([[float(t[k]) for k in "xyz"] for t in truth])
    np.testing.assert_allclose(xyz, sc.truth.xyz[:3], atol=1e-6)
    assert load_rig(tmp_path / "rig.yaml").left.image_size == (720, 720)
    frames = list(open_source(tmp_path / "left.mp4"))
    assert len(frames) == 3 and frames[0][2].shape == (720, 720, 3)
