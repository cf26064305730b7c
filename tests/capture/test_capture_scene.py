"""Synthetic hand scenes: exact ground truth through the rig's real (distorted) cameras."""

from __future__ import annotations

import numpy as np
import pytest
from capture_scenes import scene
from trajsig.calibration.projection import project_stereo
from trajsig.capture.errors import CaptureError
from trajsig.capture.hand_scene import HandScene, SceneConfig, silhouette_bias_px


def test_truth_is_the_projection_of_the_3d_centre() -> None:
    sc = scene("short")
    left, right = project_stereo(sc.rig, sc.truth.xyz)
    np.testing.assert_allclose(sc.truth.uv_left, left, atol=1e-9)
    np.testing.assert_allclose(sc.truth.uv_right, right, atol=1e-9)
    assert np.all(np.abs(sc.truth.xyz[:, 2] - 1.0) < 0.1)          # about 1 m from the rig
    assert sc.truth.radius_px.min() >= 12 and sc.truth.radius_px.max() <= 20   # ~30 px blob


def test_rendered_silhouette_is_centred_on_the_projected_centre() -> None:
    # The ray-cast, anti-aliased silhouette's centroid lies within 0.15 px of the projected 3-D
    # centre (perspective + distortion offset, measured), in both views.
    sc = scene("short")
    bias = silhouette_bias_px(sc, np.arange(0, 30, 3))
    assert bias.max() < 0.15


def test_rendering_is_deterministic_and_hand_coloured_at_the_centre() -> None:
    sc = scene("short")
    a = sc.render(7)
    b = HandScene(sc.rig, sc.config).render(7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert a[0].shape == (576, 768, 3) and a[0].dtype == np.uint8
    u, v = np.round(sc.truth.uv_left[7]).astype(int)
    b_, g_, r_ = a[0][v, u].astype(int)
    assert r_ > g_ > b_                                              # skin: R > G > B


def test_monochrome_and_occluder() -> None:
    sc = HandScene(scene("short").rig, SceneConfig(n_frames=12, monochrome=True, occlusion=(5, 3), seed=2))
    assert sc.truth.hidden.tolist() == [False] * 5 + [True] * 3 + [False] * 4
    left, right = sc.render(6)
    assert left.ndim == 2 and right.shape == (576, 768)
    # hidden: the card (uniform, non-skin) covers the hand's neighbourhood in both views
    for img, uv in ((left, sc.truth.uv_left[6]), (right, sc.truth.uv_right[6])):
        u, v = np.round(uv).astype(int)
        patch = img[v - 15:v + 16, u - 15:u + 16].astype(float)
        assert patch.std() < 6.0
    with pytest.raises(CaptureError):
        sc.render(12)
