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


def test_a_view_is_anchored_by_its_own_foreground_palm() -> None:
    """The other view vouches for a template match (fg_session._anchored) only with a palm of its
    own foreground: its chosen palm, or one within half a palm radius of its own template match;
    a template match alone, or one far from every foreground palm, does not (two templates do
    not confirm each other)."""
    fg = _cand([100.0, 100.0])
    tm = PalmCandidate(centre=np.array([104.0, 103.0]), radius=20.0, area=1.0, arm=False, box=(0, 0, 3, 3),
                       blob=fg.blob, hand=fg.hand, blob_origin=(0, 0), entry=None, from_template=True)
    assert ForegroundStereo._anchored(None, [fg]) is False
    assert ForegroundStereo._anchored(fg, [fg]) is True
    assert ForegroundStereo._anchored(tm, [fg, tm]) is True                  # 5 px < 10 px
    assert ForegroundStereo._anchored(tm, [tm]) is False
    assert ForegroundStereo._anchored(tm, [_cand([100.0, 120.0]), tm]) is False   # 17 px > 10 px


def test_a_confirmed_template_match_keeps_the_template_beyond_its_age() -> None:
    """ForegroundViewTracker.commit(..., confirmed=True) of a template match renews the template's
    life (capture.palm_template.PalmTemplate.confirm): a palm drawn on a static background, learnt
    at frame 0 from a paired palm of the foreground, is still matched 25 frames later (max_age 15)
    when every match was confirmed, and not when none was."""
    from trajsig.capture.fg_tracker import ForegroundViewTracker

    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[0:160, 0:160]
    bg = (90 + 20 * np.sin(xx / 7.0) + 10 * np.cos(yy / 11.0)).astype(np.float32)
    palm = (xx - 80) ** 2 + (yy - 80) ** 2 <= 18 ** 2
    img = np.where(palm, 150 + 30 * (xx - 80) / 18.0, bg)

    def frame() -> np.ndarray:
        return np.clip(np.repeat((img + rng.normal(0, 1.0, img.shape))[..., None], 3, axis=2), 0, 255
                       ).astype(np.uint8)

    kept = []
    for confirmed in (True, False):
        t = ForegroundViewTracker([np.clip(np.repeat(bg[..., None], 3, axis=2), 0, 255).astype(np.uint8)] * 5)
        t.observe(frame())
        disk = palm[62:99, 62:99].astype(np.uint8)
        t.commit(PalmCandidate(centre=np.array([80.0, 80.0]), radius=18.0, area=float(disk.sum()), arm=False,
                               box=(62, 62, 37, 37), blob=disk, hand=disk, blob_origin=(62, 62), entry=None),
                 paired=True)
        for _ in range(25):
            t.observe(frame())
            tm = t._template_candidate(t._cur[0], np.array([80.0, 80.0]), 8.0)
            if tm is None:
                break
            assert np.hypot(*(tm.centre - (80.0, 80.0))) < 0.5
            t.commit(tm, paired=True, confirmed=confirmed)
        kept.append(tm is not None)
    assert kept == [True, False]


def _template(centre: np.ndarray, weak: bool, r: float = 20.0) -> PalmCandidate:
    disk = np.ones((3, 3), np.uint8)
    return PalmCandidate(centre=np.asarray(centre, float), radius=r, area=1.0, arm=False, box=(0, 0, 3, 3),
                         blob=disk, hand=disk, blob_origin=(0, 0), entry=None, from_template=True, weak=weak)


def test_weak_template_matches_in_the_stereo_choice() -> None:
    """A weak template match (kept only by the appearance track's hysteresis) pairs with the other
    view's palm but never with the other view's weak match; it costs one palm radius more, so a
    palm of the foreground that pairs 0.3 radii from it is taken (and renews the template), while
    a consistent pair of the fingers 2 radii from both predictions does not beat the palm's look.
    Rig and points: 74 deg rig, the palm at 1 m; 20 px palm radii."""
    st = _stereo((np.zeros(2), np.zeros(2)))
    rig = st.session.rig
    (uv_l,), (uv_r,) = project_stereo(rig, np.array([[0.0, 0.0, 1.0]]))
    st.views[0].predict = lambda: uv_l
    st.views[1].predict = lambda: uv_r
    # two weak matches on the palm do not vouch for each other; one strong one does
    wl, wr = _template(uv_l, weak=True), _template(uv_r, weak=True)
    assert st.choose([wl], [wr]) != (wl, wr)
    st._n_epi_fail = 0
    sl = _template(uv_l, weak=False)
    assert st.choose([sl], [wr]) == (sl, wr)
    # a palm of the foreground along the right view's epipolar line, 6 px (0.3 r) from the weak
    # match, pairs with the left palm: it is taken, though the weak match is nearer the prediction
    (_,), (uv_r2,) = project_stereo(rig, np.array([[0.0, 0.0, 1.0]]) * 1.015)
    assert 3.0 < np.hypot(*(uv_r2 - uv_r)) < 8.0
    fl, fr = _cand(uv_l), _cand(uv_r2)
    assert st.choose([fl], [wr, fr]) == (fl, fr)
    assert st.choose([fl], [_template(uv_r, weak=False), fr])[1].from_template   # a strong match stays
    # the fingers, seen in both foregrounds 2 palm radii above the palm, pair as well; the palm's
    # look (a strong match left, a weak one right) is kept
    (gl,), (gr,) = project_stereo(rig, np.array([[0.0, -0.095, 1.0]]))
    assert 35.0 < np.hypot(*(gl - uv_l)) < 45.0 and 35.0 < np.hypot(*(gr - uv_r)) < 45.0
    assert st.choose([_cand(gl), sl], [_cand(gr), wr]) == (sl, wr)
