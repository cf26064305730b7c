"""Single-view CamShift tracker: sub-pixel centre against the projected truth, ROI checks."""

from __future__ import annotations

import numpy as np
import pytest
from capture_scenes import scene
from trajsig.capture.errors import CaptureError
from trajsig.capture.tracker import ViewTracker, check_roi


def _track_view(kind: str, view: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    sc = scene(kind)
    uv = (sc.truth.uv_left, sc.truth.uv_right)[view]
    tr = ViewTracker()
    err, err_cs = [], []
    for k in range(n):
        img = sc.render(k)[view]
        if k == 0:
            u, r = uv[0], sc.truth.radius_px[0, view]
            obs = tr.initialise(img, (u[0] - r, u[1] - r, 2 * r, 2 * r))
        else:
            obs = tr.update(img)
        err.append(obs.centre - uv[k])
        err_cs.append(obs.camshift_centre - uv[k])
    return np.array(err), np.array(err_cs)


def test_refined_centre_is_subpixel_and_camshift_centre_is_biased_by_shading() -> None:
    err, err_cs = _track_view("short", 0, 30)
    assert np.all(np.isfinite(err))
    rms = np.sqrt(np.mean(np.sum(err**2, axis=1)))
    rms_cs = np.sqrt(np.mean(np.sum(err_cs**2, axis=1)))
    assert rms < 0.25                      # px, measured ~0.11
    assert rms_cs > 2 * rms                # the window centroid is pulled towards the lit side


def test_roi_validation() -> None:
    assert check_roi((10, 20, 30, 40), (768, 576)) == (10, 20, 30, 40)
    with pytest.raises(CaptureError, match="outside the 768x576 frame"):
        check_roi((750, 20, 30, 40), (768, 576), "--roi-left")
    with pytest.raises(CaptureError, match="smaller than 4x4"):
        check_roi((10, 20, 2, 40), (768, 576))
    tr = ViewTracker()
    img = scene("short").render(0)[0]
    with pytest.raises(CaptureError, match="outside"):
        tr.initialise(img, (-5, 0, 20, 20))
    with pytest.raises(CaptureError, match="before initialise"):
        ViewTracker().update(img)
    # a grey ROI (no saturated pixels) in a colour frame holds no usable hand colour
    grey = img.copy()
    grey[100:130, 100:130] = 128
    with pytest.raises(CaptureError, match="no usable hand pixels"):
        ViewTracker().initialise(grey, (100, 100, 30, 30))


def test_unreadable_frame_is_lost_and_tracking_continues() -> None:
    sc = scene("short")
    uv = sc.truth.uv_left
    tr = ViewTracker()
    u, r = uv[0], sc.truth.radius_px[0, 0]
    tr.initialise(sc.render(0)[0], (u[0] - r, u[1] - r, 2 * r, 2 * r))
    assert tr.update(sc.render(1)[0]).lost is False
    lost = tr.update(None)
    assert lost.lost and np.all(np.isnan(lost.centre))
    back = tr.update(sc.render(3)[0])
    assert not back.lost and np.hypot(*(back.centre - uv[3])) < 0.5
