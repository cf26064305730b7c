"""Moving round blobs (``capture.motion_blob``) and the size-based depth (``capture.size_depth``)
against synthetic images and analytic depths with known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.calibration.projection import to_right
from trajsig.calibration.rig import Camera
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.motion_blob import BlobConfig, BlobDetector, median_background
from trajsig.capture.size_depth import size_depth, size_depth_summary
from trajsig.signature.trajectory import Trajectory

SIZE = (320, 240)
CAM = Camera(np.array([[800.0, 0, 160], [0, 800.0, 120], [0, 0, 1]]), np.zeros(5), SIZE)


def _frame(rng: np.random.Generator, bg: np.ndarray, centre: tuple[float, float] | None, diameter: float,
           level: float) -> np.ndarray:
    """Background + a disk of grey ``level`` (anti-aliased 16x, Gaussian blur sigma 0.8 px) + noise."""
    img = bg.copy()
    if centre is not None:
        s = 16
        big = np.zeros((SIZE[1] * s, SIZE[0] * s), np.uint8)
        cv2.circle(big, (round(centre[0] * s + s / 2 - 0.5), round(centre[1] * s + s / 2 - 0.5)),
                   round(diameter * s / 2), 255, -1)
        cover = cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA).astype(np.float64) / 255.0
        img = img * (1 - cover) + level * cover
    img = cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0, 1.5, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _scene_background(rng: np.random.Generator) -> np.ndarray:
    y, x = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    return 90.0 + 40.0 * (x > 200) + 0.1 * y + rng.normal(0, 0.0, (SIZE[1], SIZE[0]))


def _measure_disk(d: float, u: float, v: float, level: float) -> tuple[float, float]:
    """Centre error and diameter error (px) of one rendered disk against its truth."""
    rng = np.random.default_rng(1)
    bg = _scene_background(rng)
    frames = [_frame(rng, bg, None, 0, 0) for _ in range(5)]
    det = BlobDetector(CAM, median_background(frames), BlobConfig(bg_frames=5))
    det.detect(frames[-1])
    blobs = det.detect(_frame(rng, bg, (u, v), d, level))
    assert blobs, "the disk is found"
    b = blobs[0]
    return float(np.hypot(*(b.centre - (u, v)))), float(abs(b.diameter - d))


STEP_X = 200.0                                                   # the background's 40-level step


@settings(max_examples=12, deadline=None)
@given(d=st.floats(8.0, 40.0), side=st.floats(0.0, 1.0), v=st.floats(50.0, 190.0),
       level=st.sampled_from([20.0, 200.0]))
def test_blob_centre_and_diameter_of_a_disk(d: float, side: float, v: float, level: float) -> None:
    # A disk wholly on one side of the background step (u in [60, 260]); a grid scan of 996 such
    # disks gave at most 0.09 px centre and 0.36 px diameter error.
    lo, hi = (60.0, STEP_X - d / 2 - 1) if side < 0.5 else (STEP_X + d / 2 + 1, 260.0)
    u = lo + (hi - lo) * (side % 0.5) * 2
    centre_err, diameter_err = _measure_disk(d, u, v, level)
    assert centre_err < 0.35
    assert diameter_err < 0.6                                  # px, at half the local contrast


@pytest.mark.parametrize("d,u", [(32.0, 210.0), (28.0, 190.0), (16.0, 203.0)])
def test_disk_across_a_background_step_is_measured_less_well(d: float, u: float) -> None:
    # Across a 40-level step of the background the local contrast differs on the two sides, so
    # the half-contrast outline is biased: a grid scan of 138 straddling disks gave up to 0.89 px
    # centre and 1.51 px diameter error (documented in docs/capture.md). Bound those, not 0.6 px.
    centre_err, diameter_err = _measure_disk(d, u, 190.0, 200.0)
    assert centre_err < 1.0
    assert diameter_err < 2.0


def test_static_and_elongated_blobs_are_rejected() -> None:
    rng = np.random.default_rng(2)
    bg = _scene_background(rng)
    frames = [_frame(rng, bg, None, 0, 0) for _ in range(5)]
    det = BlobDetector(CAM, median_background(frames), BlobConfig(bg_frames=5, bg_rate=0.0))
    bar = bg.copy()
    bar[100:106, 40:140] = 10.0                                  # a long thin object (an arm, a bat)
    disk = _frame(rng, bar, (250, 60), 16, 10.0)
    det.detect(disk)
    blobs = det.detect(disk)                                     # nothing moved since the last frame
    assert blobs == []
    det2 = BlobDetector(CAM, median_background(frames), BlobConfig(bg_frames=5, bg_rate=0.0))
    det2.detect(frames[0])
    found = det2.detect(disk)
    assert len(found) == 1 and np.hypot(*(found[0].centre - (250, 60))) < 0.5


def _sphere(rng: np.random.Generator, centre: tuple[float, float], diameter: float,
            light: tuple[float, float, float]) -> np.ndarray:
    """A Lambertian sphere on a flat background whose shadow side and limb fade into the background
    (ambient = background = 30 grey levels, +40 where lit), 8x supersampled, blurred, noisy."""
    s = 8
    y, x = np.mgrid[0:SIZE[1] * s, 0:SIZE[0] * s]
    dx = ((x + 0.5) / s - 0.5 - centre[0]) / (diameter / 2)
    dy = ((y + 0.5) / s - 0.5 - centre[1]) / (diameter / 2)
    rho2 = dx * dx + dy * dy
    lv = np.asarray(light, dtype=np.float64) / np.linalg.norm(light)
    shade = np.clip(dx * lv[0] + dy * lv[1] + np.sqrt(np.clip(1 - rho2, 0, 1)) * lv[2], 0, None)
    big = np.where(rho2 < 1, 30.0 + 40.0 * shade, 30.0)
    img = cv2.GaussianBlur(cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA), (0, 0), 0.8)
    return np.clip(np.round(img + rng.normal(0, 1.5, img.shape)), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("light", [(0, 0, 1), (1, 0, 1), (1, -1, 1)])
@pytest.mark.parametrize("d", [10.0, 20.0, 50.0])
def test_shaded_sphere_is_measured_at_most_a_few_px_small(d: float, light: tuple) -> None:
    # A lit sphere's limb fades to the background, so no threshold sees its silhouette: measured
    # -2 .. -5 px for 10-20 px spheres and front-lit ones, up to -8.5 px for a side-lit 50 px one
    # (the BYU ball is 2-3.5 px short, docs/capture.md); without the strong-side rays a side-lit
    # 50 px sphere came out 14-18 px small.
    rng = np.random.default_rng(3)
    bg = np.full((SIZE[1], SIZE[0]), 30.0)
    frames = [np.clip(np.round(bg + rng.normal(0, 1.5, bg.shape)), 0, 255).astype(np.uint8) for _ in range(5)]
    det = BlobDetector(CAM, median_background(frames), BlobConfig(bg_frames=5))
    det.detect(frames[-1])
    blobs = det.detect(_sphere(rng, (150.3, 110.6), d, light))
    assert blobs
    assert -max(5.5, 0.2 * d) < blobs[0].diameter - d < 0.0


def test_size_depth_of_an_exact_ball_is_zero() -> None:
    rig = make_tm765_rig()
    t = np.arange(6) / 30.0
    xyz = np.column_stack([0.1 * t, 0.05 - 0.2 * t, 3.0 - 10.0 * t])   # a ball flying at the rig (m)
    D = 0.0737
    zr = to_right(rig, xyz)[:, 2]
    cols = {"diameter_left": rig.left.fx * D / xyz[:, 2], "diameter_right": rig.right.fx * D / zr}
    sd = size_depth(Trajectory(t, xyz, cols), rig, D)
    np.testing.assert_allclose(sd.rel_left, 0.0, atol=1e-12)
    np.testing.assert_allclose(sd.rel_right, 0.0, atol=1e-12)
    s = size_depth_summary(sd)
    assert s["n"] == 6 and s["median_abs_rel"] < 1e-12
    assert s["median_implied_diameter"] == pytest.approx(D)
    # a ball 10 % smaller than assumed images 10 % smaller: size-based depth 1/0.9 too far
    sd2 = size_depth(Trajectory(t, xyz, {k: 0.9 * v for k, v in cols.items()}), rig, D)
    np.testing.assert_allclose(sd2.rel_left, 0.9 - 1.0, atol=1e-12)
    assert size_depth_summary(sd2)["median_implied_diameter"] == pytest.approx(0.9 * D)
