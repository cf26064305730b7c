"""capture.blob_labels (BBDT labelling) gives cv2's default 8-connectivity labels, and
capture.opencv_threads sets OpenCV's pool for a run and restores it."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest
from trajsig.capture.blob_labels import components, components_with_stats
from trajsig.capture.errors import CaptureError
from trajsig.capture.opencv_threads import opencv_threads
from trajsig.capture.stereo_tracking import StereoTrackingConfig


def test_two_blobs_known_labels_and_stats() -> None:
    m = np.zeros((20, 30), np.uint8)
    m[2:6, 3:8] = 1            # 4 x 5 = 20 px, first in raster order
    m[10:13, 20:22] = 1        # 3 x 2 = 6 px
    m[13, 22] = 1              # touches the second blob diagonally only (8-connected to it)
    n, lab, stats, cent = components_with_stats(m)
    assert n == 3
    assert lab[3, 4] == 1 and lab[11, 21] == 2 and lab[13, 22] == 2 and lab[0, 0] == 0
    np.testing.assert_array_equal(stats[1], [3, 2, 5, 4, 20])
    np.testing.assert_array_equal(stats[2], [20, 10, 3, 4, 7])
    np.testing.assert_allclose(cent[1], [5.0, 3.5])
    n2, lab2 = components(m)
    assert n2 == 3
    np.testing.assert_array_equal(lab2, lab)


@pytest.mark.parametrize("threads", [1, 2])
def test_same_as_opencv_default_on_random_masks(threads: int) -> None:
    rng = np.random.default_rng(4)
    before = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        for _ in range(60):
            h, w = (int(v) for v in rng.integers(1, 200, 2))
            m = (rng.random((h, w)) > rng.uniform(0.3, 0.95)).astype(np.uint8)
            ref = cv2.connectedComponentsWithStats(m, connectivity=8)
            got = components_with_stats(m)
            assert got[0] == ref[0]
            for a, b in zip(got[1:], ref[1:], strict=True):
                np.testing.assert_array_equal(a, b)   # NaN centroids of an empty label match too
            n, lab = components(m)
            assert n == ref[0]
            np.testing.assert_array_equal(lab, ref[1])
    finally:
        cv2.setNumThreads(before)


def test_opencv_threads_sets_and_restores_nested_and_concurrent() -> None:
    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        with opencv_threads(1):
            assert cv2.getNumThreads() == 1
            with opencv_threads(1):
                assert cv2.getNumThreads() == 1
            assert cv2.getNumThreads() == 1           # the outer run is still going
            seen = []
            t = threading.Thread(target=lambda: seen.append(_inside()))
            t.start()
            t.join()
            assert seen == [1] and cv2.getNumThreads() == 1
        assert cv2.getNumThreads() == 2
        with opencv_threads(None):
            assert cv2.getNumThreads() == 2
        with pytest.raises(RuntimeError), opencv_threads(1):
            raise RuntimeError("a failed run restores the setting too")
        assert cv2.getNumThreads() == 2
        with opencv_threads(1):
            cv2.setNumThreads(2)            # somebody else changes it meanwhile: left alone
        assert cv2.getNumThreads() == 2
        cv2.setNumThreads(1)
        with opencv_threads(1):
            cv2.setNumThreads(2)
        assert cv2.getNumThreads() == 2      # not set back to the 1 saved at the start
    finally:
        cv2.setNumThreads(before)


def _inside() -> int:
    with opencv_threads(1):
        return cv2.getNumThreads()


def test_config_rejects_zero_threads() -> None:
    with pytest.raises(CaptureError, match="opencv_threads"):
        StereoTrackingConfig(opencv_threads=0)
    assert StereoTrackingConfig().opencv_threads == 1
