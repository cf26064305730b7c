"""The synthetic TM-765 stereo rig and its renders: geometry against the analytic camera model."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from trajsig.calibration.board import Board, detect_board
from trajsig.calibration.image_io import expand_source, read_grey
from trajsig.calibration.projection import project
from trajsig.calibration.rig_io import load_rig
from trajsig.calibration.synthetic import (
    TM765_SIZE,
    add_sensor_noise,
    distort_ideal_image,
    ideal_to_distorted_maps,
    make_tm765_rig,
    render_board_views,
    scaled_camera_matrix,
    write_board_views,
)

BOARD = Board(9, 6, 0.04)


@pytest.fixture(scope="module")
def rig():
    return make_tm765_rig(seed=5, baseline=0.22, toe_in_deg=5.0)


@pytest.fixture(scope="module")
def views(rig):
    return render_board_views(rig, BOARD, 5, seed=9, n_partial=2)


def test_rig_is_like_the_papers(rig) -> None:
    for cam in (rig.left, rig.right):
        assert cam.image_size == TM765_SIZE == (768, 576)
        assert 900 < cam.fx < 1100 and abs(cam.fy / cam.fx - 1) < 0.005
        assert np.all(np.abs(cam.principal_point - [383.5, 287.5]) < 15)
        assert cam.dist.size == 5 and np.all(cam.dist != 0)
        assert cam.dist[0] < 0  # barrel distortion
    assert rig.baseline == pytest.approx(0.22, rel=0.02)
    # toe-in: the optical axes converge by about toe_in_deg (plus <= 0.3 deg roll/pitch)
    axis_r = rig.R.T @ [0, 0, 1]
    ang = np.degrees(np.arccos(axis_r[2]))
    assert 4.5 < ang < 5.5 and axis_r[0] < 0   # the right camera looks towards the left one
    assert rig.right_center[0] > 0.2


def test_rig_is_deterministic_from_seed() -> None:
    a, b, c = make_tm765_rig(seed=1), make_tm765_rig(seed=1), make_tm765_rig(seed=2)
    assert np.array_equal(a.left.K, b.left.K) and np.array_equal(a.T, b.T)
    assert not np.array_equal(a.left.K, c.left.K)


@pytest.mark.parametrize("s", [1, 2])
def test_ideal_to_distorted_maps_invert_the_lens(rig, s: int) -> None:
    cam = rig.right
    mx, my = ideal_to_distorted_maps(cam, s)
    w, h = cam.image_size
    assert mx.shape == my.shape == (h * s, w * s) and mx.dtype == np.float32
    Ks = scaled_camera_matrix(cam.K, s)
    rng = np.random.default_rng(0)
    iy, ix = rng.integers(0, h * s, 500), rng.integers(0, w * s, 500)
    # the ideal-image pixel the map points to, as a ray, projects to that distorted (sub)pixel
    ray = np.column_stack([(mx[iy, ix] - Ks[0, 2]) / Ks[0, 0], (my[iy, ix] - Ks[1, 2]) / Ks[1, 1],
                           np.ones(500)])
    px = project(cam, ray)
    want = np.column_stack([(ix + 0.5) / s - 0.5, (iy + 0.5) / s - 0.5])
    assert np.abs(px - want).max() < 2e-3


def test_distort_ideal_image_moves_a_blob_to_its_projection(rig) -> None:
    cam, s = rig.left, 3
    X = np.array([0.21, -0.13, 1.0])  # towards a corner: strong distortion
    Ks = scaled_camera_matrix(cam.K, s)
    c = Ks @ X / X[2]
    w, h = cam.image_size
    yy, xx = np.mgrid[0:h * s, 0:w * s].astype(np.float32)
    ideal = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * (3.0 * s) ** 2)).astype(np.float32)
    img = distort_ideal_image(cam, ideal, s)
    assert img.shape == (h, w)
    win = img > 0.05 * img.max()
    ys, xs = np.nonzero(win)
    wts = img[ys, xs]
    centroid = np.array([np.sum(xs * wts), np.sum(ys * wts)]) / wts.sum()
    true = project(cam, X.reshape(1, 3))[0]
    assert np.linalg.norm(true - [cam.K[0, 2], cam.K[1, 2]]) > 200
    assert np.linalg.norm(centroid - true) < 0.1


def test_sensor_noise_has_the_requested_sigma() -> None:
    rng = np.random.default_rng(0)
    flat = np.full((200, 300), 120.0, np.float32)
    noisy = add_sensor_noise(flat, 2.0, rng)
    assert noisy.dtype == np.uint8
    assert np.std(noisy.astype(float)) == pytest.approx(np.sqrt(2.0**2 + 1 / 12), rel=0.05)
    assert add_sensor_noise(np.full((4, 4), 300.0), 1.0, rng).max() == 255


def test_renders_have_truthful_corners(views, rig) -> None:
    full = [v for v in views if v.in_left and v.in_right]
    assert len(full) == 3
    for v in full:
        assert v.left.shape == (576, 768) and v.left.dtype == np.uint8
        for img, truth in ((v.left, v.corners_left), (v.right, v.corners_right)):
            det = detect_board(img, BOARD)
            assert det.usable
            c = det.corners
            if np.linalg.norm(c[0] - truth[0]) > np.linalg.norm(c[-1] - truth[0]):
                c = c[::-1]
            # the detector finds the rendered corners where the camera model puts them
            assert np.sqrt(np.mean(np.sum((c - truth) ** 2, axis=1))) < 0.15
            assert np.max(np.linalg.norm(c - truth, axis=1)) < 0.5


def test_partial_views_are_cut_in_one_camera(views) -> None:
    cut = [v for v in views if not (v.in_left and v.in_right)]
    assert len(cut) == 2
    for v in cut:
        img = v.right if not v.in_right else v.left
        assert not detect_board(img, BOARD).found


def test_render_is_deterministic_and_colour_mode(rig) -> None:
    a = render_board_views(rig, BOARD, 1, seed=4, n_partial=0, supersample=2)
    b = render_board_views(rig, BOARD, 1, seed=4, n_partial=0, supersample=2)
    assert np.array_equal(a[0].left, b[0].left) and np.array_equal(a[0].t_board, b[0].t_board)
    c = render_board_views(rig, BOARD, 1, seed=4, n_partial=0, supersample=2, monochrome=False)
    assert c[0].left.shape == (576, 768, 3)
    assert np.abs(cv2.cvtColor(c[0].left, cv2.COLOR_BGR2GRAY).astype(float) - a[0].left).mean() < 30


def test_write_board_views(tmp_path, views, rig) -> None:
    left, right = write_board_views(views, tmp_path, rig=rig, board=BOARD)
    files = expand_source(left)
    assert [f.name for f in files] == [f"{k:02d}.png" for k in range(1, 6)]
    assert np.array_equal(read_grey(files[0]), views[0].left)
    assert len(expand_source(str(right / "*.png"))) == 5
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert len(truth["views"]) == 5 and truth["board"]["cols"] == 9
    back = load_rig(tmp_path / truth["rig"])
    np.testing.assert_allclose(back.T, rig.T)
