"""The foreground trackers' stereo choice (capture.fg_session.ForegroundStereo.choose) when the
two views' palms do not agree: only the view still locked keeps its palm."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from trajsig.calibration.projection import project_stereo
from trajsig.capture.arm_scene import make_converging_rig
from trajsig.capture.fg_session import ForegroundStereo
from trajsig.capture.hand_region import PalmCandidate


def _cand(centre: np.ndarray, r: float = 20.0) -> PalmCandidate:
    disk = np.ones((3, 3), np.uint8)
    return PalmCandidate(centre=np.asarray(centre, float), radius=r, area=1.0, arm=False, box=(0, 0, 3, 3),
                         blob=disk, hand=disk, blob_origin=(0, 0), entry=None)


def _stereo(preds: tuple[np.ndarray, np.ndarray]) -> ForegroundStereo:
    st = ForegroundStereo.__new__(ForegroundStereo)
    st.session = SimpleNamespace(rig=make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1),
                                 cfg=SimpleNamespace(epipolar_tol_px=None))
    st.views = tuple(SimpleNamespace(tracking=True, predict=lambda p=p: p, reference_radius=20.0)
                     for p in preds)
    st._n_epi_fail = 0
    return st


def test_the_view_nearer_its_prediction_keeps_its_palm() -> None:
    st = _stereo((np.zeros(2), np.zeros(2)))
    rig = st.session.rig
    uv_l, uv_r = (uv[0] for uv in project_stereo(rig, np.array([[0.0, 0.0, 1.0]])))
    st.views[0].predict = lambda: uv_l + np.array([1.0, 2.0])
    st.views[1].predict = lambda: uv_r
    # the right palm jumped onto the fingers
    good_l, wrong_r = _cand(uv_l), _cand(uv_r + np.array([0.0, 45.0]))
    assert st.choose([good_l], [wrong_r]) == (good_l, None)
    # the left palm now the wrong one: the right keeps its palm instead
    st._n_epi_fail = 0
    wrong_l, good_r = _cand(uv_l + np.array([0.0, 40.0])), _cand(uv_r + np.array([2.0, 0.0]))
    assert st.choose([wrong_l], [good_r]) == (None, good_r)
    # both far from their predictions: neither is kept; a consistent pair is taken as it is
    st._n_epi_fail = 0
    assert st.choose([wrong_l], [_cand(uv_r - np.array([0.0, 45.0]))]) == (None, None)
    assert st.choose([good_l], [good_r]) == (good_l, good_r)


def test_epipolar_error_matrix_is_the_pairwise_error() -> None:
    from trajsig.capture.pairing import epipolar_error_matrix, epipolar_error_px
    rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
    rng = np.random.default_rng(0)
    left, right = rng.uniform(50, 430, (3, 2)), rng.uniform(50, 430, (4, 2))
    m = epipolar_error_matrix(rig, left, right)
    assert m.shape == (3, 4)
    want = [[epipolar_error_px(rig, a, b) for b in right] for a in left]
    np.testing.assert_allclose(m, want, rtol=1e-12)
    assert epipolar_error_matrix(rig, left, np.zeros((0, 2))).shape == (3, 0)
