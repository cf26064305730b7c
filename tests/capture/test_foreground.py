"""The static-camera background model (capture.foreground) and the palm of a foreground blob
(capture.hand_region), against scenes with known truth: a textured static background, a moving
disk, exposure / white-balance drift, a "ghost" and a forearm running to the border."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.foreground import BackgroundModel, ForegroundConfig, channel_max
from trajsig.capture.hand_region import palm_candidates

H, W = 120, 160


def _background(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    base = 110 + 40 * np.sin(xx / 9.0)[..., None] * np.array([1.0, 0.8, 0.6], np.float32)
    return np.clip(base + 20 * np.cos(yy / 13.0)[..., None] + rng.normal(0, 1, (H, W, 3)), 0, 255)


def _frame(bg: np.ndarray, centre: tuple[float, float] | None, gain: tuple[float, float, float],
           rng: np.random.Generator) -> np.ndarray:
    img = bg.copy()
    if centre is not None:
        cv2.circle(img, (int(centre[0]), int(centre[1])), 12, (60, 90, 200), -1)
    img = img * np.asarray(gain, np.float32) + rng.normal(0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _disk(centre: tuple[float, float]) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    cv2.circle(m, (int(centre[0]), int(centre[1])), 12, 1, -1)
    return m


def test_moving_disk_under_white_balance_drift_is_the_foreground() -> None:
    rng = np.random.default_rng(1)
    bg = _background()
    path = [(30 + 5 * k, 40 + 2 * k) for k in range(20)]
    frames = [_frame(bg, p, (1.0, 1.0, 1.0), rng) for p in path]
    model = BackgroundModel(frames)                   # the disk moves: absent from the median
    # 12 % exposure drift, with the channels drifting apart (white balance)
    for k, p in enumerate(path):
        g = (1 + 0.006 * k, 1 + 0.004 * k, 1 - 0.003 * k)
        fg, gain = model.foreground(_frame(bg, p, g, rng))
        truth = _disk(p)
        inter = np.count_nonzero(fg & truth)
        assert inter / np.count_nonzero(fg | truth) > 0.85, k
        assert np.count_nonzero(fg & ~truth.astype(bool)) < 0.002 * H * W, k
        np.testing.assert_allclose(gain, g, atol=0.01)


def test_ghost_of_the_start_is_absorbed() -> None:
    """A disk resting through all the frames the model starts from is in its background; once the
    disk leaves, its ghost (an outline that is an edge of the background, not of the frame) is
    foreground until it has been unchanged for ghost_still frames, and then it is background at
    once (copied, not blended in at ``rate``)."""
    rng = np.random.default_rng(2)
    bg = _background()
    cfg = ForegroundConfig()
    model = BackgroundModel([_frame(bg, (50, 60), (1, 1, 1), rng) for _ in range(5)], cfg)
    ghost = _disk((50, 60)).astype(bool)
    area = []
    for _ in range(cfg.ghost_still + 6):
        fg, _ = model.foreground(_frame(bg, (120, 60), (1, 1, 1), rng))
        area.append(np.count_nonzero(fg.astype(bool) & ghost) / ghost.sum())
    assert area[0] > 0.9                              # the ghost is seen at first ...
    assert max(area[cfg.ghost_still + 1:]) < 0.05     # ... and gone the frame after it settled
    assert np.count_nonzero(np.asarray(area) > 0.5) == cfg.ghost_still + 1


def test_a_resting_disk_is_not_a_ghost() -> None:
    """A disk that comes in and then rests (not marked as hand: e.g. a slow hand not tracked yet)
    stays foreground for absorb_after frames: its outline is an edge of the frame, so it is not
    taken for a ghost however still it is; then it is background (an object put down)."""
    rng = np.random.default_rng(6)
    bg = _background()
    cfg = ForegroundConfig(absorb_after=40)
    model = BackgroundModel([_frame(bg, None, (1, 1, 1), rng) for _ in range(5)], cfg)
    disk = _disk((80, 60)).astype(bool)
    area = []
    for k in range(cfg.absorb_after + 28):
        fg, _ = model.foreground(_frame(bg, (60 + min(k, 20), 60), (1, 1, 1), rng))
        area.append(np.count_nonzero(fg.astype(bool) & disk) / disk.sum())
    # resting at (80, 60) from frame 20 on (its left part from frame 0): foreground until its
    # pixels have been still for absorb_after frames, then background
    assert min(area[20:cfg.absorb_after]) > 0.9
    assert max(area[20 + cfg.absorb_after + 2:]) < 0.05


def test_hand_pixels_are_not_learnt() -> None:
    """A disk that stops moving stays foreground while the caller marks it as hand."""
    rng = np.random.default_rng(3)
    bg = _background()
    model = BackgroundModel([_frame(bg, None, (1, 1, 1), rng) for _ in range(5)])
    hand = cv2.dilate(_disk((80, 60)), np.ones((5, 5), np.uint8)).astype(bool)
    for _ in range(30):
        fg, _ = model.foreground(_frame(bg, (80, 60), (1, 1, 1), rng), hand)
    assert np.count_nonzero(fg & _disk((80, 60))) / _disk((80, 60)).sum() > 0.9


def test_saturated_flicker_is_not_foreground() -> None:
    rng = np.random.default_rng(4)
    bg = _background()
    bg[20:60, 20:80] = (250, 250, 40)                 # a bright patch near saturation
    model = BackgroundModel([_frame(bg, None, (1, 1, 1), rng) for _ in range(5)])
    fg, _ = model.foreground(_frame(bg, None, (1.1, 1.1, 1.1), rng))
    assert np.count_nonzero(fg[20:60, 20:80]) < 0.01 * 40 * 60


def test_channel_max() -> None:
    img = np.random.default_rng(5).integers(0, 255, (7, 9, 3)).astype(np.uint8)
    np.testing.assert_array_equal(channel_max(img), img.max(axis=2))
    np.testing.assert_array_equal(channel_max(img[..., 0]), img[..., 0])


def _arm_mask(c: tuple[float, float], r: float, angle: float, size: tuple[int, int] = (200, 160)
              ) -> np.ndarray:
    """A palm disk of radius r at c and a forearm about r/2 half-wide (distance-transform value)
    running to the image border (a forearm nearly as wide as the palm, >= 0.8 r, joins the palm's
    inner set: capture/palm.py)."""
    w, h = size
    m = np.zeros((h, w), np.uint8)
    cv2.circle(m, (round(c[0] * 16), round(c[1] * 16)), round(r * 16), 1, -1, cv2.LINE_8, 4)
    d = np.array([np.sin(angle), np.cos(angle)])
    far = np.asarray(c) + 400 * d
    cv2.line(m, (round(c[0]), round(c[1])), (round(far[0]), round(far[1])), 1, max(round(0.9 * r), 1))
    return m


@settings(max_examples=20, deadline=None)
@given(cx=st.floats(60, 140), cy=st.floats(40, 80), r=st.floats(9, 18), angle=st.floats(-0.8, 0.8))
def test_palm_of_a_forearm_blob_is_the_disk_centre(cx: float, cy: float, r: float, angle: float) -> None:
    """Invariance: wherever the palm is and whichever way the forearm runs off the image, the
    candidate is the palm disk (within 1 px and 10 % of its radius), flagged as carrying an arm."""
    m = _arm_mask((cx, cy), r, angle)
    cands = palm_candidates(m, (0, 0))
    assert len(cands) == 1
    c = cands[0]
    assert c.arm and c.entry is not None
    assert np.hypot(c.centre[0] - cx, c.centre[1] - cy) < 1.0
    assert c.radius == pytest.approx(r, rel=0.1)


def test_palm_at_half_resolution_is_reported_in_full_resolution_pixels() -> None:
    m = _arm_mask((100.0, 60.0), 14.0, 0.3)
    small = cv2.resize(m, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_NEAREST)
    c = palm_candidates(small, (0, 0), scale=0.5)[0]
    assert np.hypot(*(c.centre - (100.0, 60.0))) < 1.5
    assert c.radius == pytest.approx(14.0, rel=0.15)


def test_given_entry_overrides_the_crop_edges() -> None:
    """A crop cuts the blob on several sides; with the forearm's entry from the whole frame the
    palm is still the disk, not the middle of the cut forearm."""
    m = _arm_mask((100.0, 50.0), 14.0, 0.0)
    x, y = 70, 20
    crop = m[y:y + 90, x:x + 60]                      # the forearm leaves the crop at the bottom
    entry = np.array([100.0, 159.0])                  # where it meets the image border
    c = palm_candidates(crop, (x, y), entry=entry)[0]
    assert np.hypot(*(c.centre - (100.0, 50.0))) < 1.0


def test_a_piece_of_forearm_is_not_the_blob_end() -> None:
    from trajsig.capture.blob_geometry import is_blob_end

    m = _arm_mask((100.0, 40.0), 12.0, 0.0)              # forearm runs down to the border (y = 159)
    entry = np.array([100.0, 159.0])
    hand = (70, 10, 60, 60)                               # the palm with the forearm leaving at the bottom
    arm = (70, 70, 60, 50)                                # a piece of forearm, cut at top and bottom
    for rect, is_end in ((hand, True), (arm, False)):
        x, y, w, h = rect
        cd = palm_candidates(m[y:y + h, x:x + w], (x, y), entry=entry)[0]
        assert is_blob_end(cd, rect, entry) is is_end



@pytest.mark.parametrize("command", ["track", "run"])
@pytest.mark.parametrize("value", ["colour", "foreground"])
def test_segmentation_option_reaches_the_tracker(command: str, value: str) -> None:
    from trajsig.cli import build_parser
    from trajsig.commands.run import tracking_config

    argv = [command, "--left", "l.avi", "--right", "r.avi", "--rig", "rig.yaml", "--segmentation", value]
    argv += ["-o", "t.csv"] if command == "track" else ["--out", "o"]
    assert tracking_config(build_parser(argv).parse_args(argv)).segmentation == value


def test_segmentation_option_rejects_other_values(capsys: pytest.CaptureFixture[str]) -> None:
    from trajsig.cli import main

    with pytest.raises(SystemExit) as ex:
        main(["track", "--left", "l.avi", "--right", "r.avi", "--rig", "rig.yaml", "-o", "t.csv",
              "--segmentation", "skin"])
    assert ex.value.code != 0
    assert "--segmentation" in capsys.readouterr().err


def test_a_frame_with_nothing_moving_says_so() -> None:
    """A searching tracker shown its own static background has no candidate and no rejection:
    its note is "no moving blob", never a count of zero rejections ("rejected 0 still")."""
    rng = np.random.default_rng(3)
    scene = rng.integers(60, 200, size=(120, 160, 3), dtype=np.uint8)
    tracker = ForegroundViewTracker([scene.copy() for _ in range(5)])
    assert tracker.observe(scene.copy()) == []
    assert tracker.rejection_note() == "no moving blob"


def test_a_band_across_the_frame_is_not_a_hand_end() -> None:
    """A moving band from border to border has no end away from where it enters: the note names
    the test that dropped it ("not the blob's end"), not "no moving blob"."""
    rng = np.random.default_rng(3)
    scene = cv2.GaussianBlur(rng.integers(60, 200, size=(120, 160, 3), dtype=np.uint8), (5, 5), 0)
    tracker = ForegroundViewTracker([scene.copy() for _ in range(5)])
    notes = []
    for k in range(3):
        img = scene.copy()
        cv2.rectangle(img, (0, 40 + 4 * k), (159, 60 + 4 * k), (40, 90, 220), -1)
        assert tracker.observe(img) == []
        notes.append(tracker.rejection_note())
        tracker.commit(None)
    assert notes == ["rejected 1 still", "rejected 1 not the blob's end", "rejected 1 not the blob's end"]


def test_a_saturated_channel_is_not_learnt() -> None:
    """A bright wall whose red channel saturates while the white balance drifts up and back: the
    saturated values (255 after the gain correction) are not learnt into the background, so the
    wall is not foreground once the drift is over."""
    rng = np.random.default_rng(7)
    bg = _background()
    bg[10:50, 20:120] = (150, 170, 238)             # BGR: a pink-white wall, red near saturation
    model = BackgroundModel([_frame(bg, None, (1, 1, 1), rng) for _ in range(5)])
    drift = [1 + 0.012 * k for k in range(15)] + [1.18] * 30 + [1.18 - 0.012 * k for k in range(16)]
    for g in drift:
        model.foreground(_frame(bg, None, (1, 1, g), rng))
    fg, _ = model.foreground(_frame(bg, None, (1, 1, 1), rng))
    assert np.count_nonzero(fg[10:50, 20:120]) < 0.01 * 40 * 100
    assert np.all(model.bg[10:50, 20:120, 2] < 250)



@pytest.mark.parametrize("sigma", [0.7, 1.1, 1.6, 2.3, 3.2])
def test_interpolated_median_of_rounded_differences_is_the_continuous_one(sigma: float) -> None:
    """|N(0, sigma)| rounded to grey levels (a difference image): the interpolated median is the
    continuous one, 0.6745 sigma, within 10 %; the plain median (an integer: 0 at sigma 0.7, 1 at
    1.1, 2 at 2.3) is 100 %, 35 % and 29 % off, at noise levels that H.264 footage has (session 11:
    the x264 copies' threshold jumped between 10 and 14.8 grey levels from frame to frame)."""
    from trajsig.capture.foreground import interpolated_median

    rng = np.random.default_rng(int(10 * sigma))
    d = np.round(np.abs(rng.normal(0, sigma, 200_000))).astype(np.uint8)
    assert interpolated_median(d) == pytest.approx(0.6745 * sigma, rel=0.10)
    assert interpolated_median(np.zeros(0, np.uint8)) == 0.0
    assert interpolated_median(np.array([1, 1, 2, 2], np.uint8)) == pytest.approx(1.5)
    assert interpolated_median(np.array([0, 0, 0, 5], np.uint8)) == pytest.approx(1 / 3)


@pytest.mark.parametrize("sigma", [2.0, 2.8])
def test_foreground_threshold_is_five_noise_levels_of_the_frame(sigma: float) -> None:
    """A static background and frames that differ from it by Gaussian noise of known sigma per
    channel: the threshold is 5 robust noise levels of max_c |F_c - B_c|, 5 x 1.4826 x its median
    (1.2638 sigma: (2 Phi(x / sigma) - 1)^3 = 1/2), within 6 % at every frame. With the plain
    median of the integer differences (2 or 3; 3 or 4) it is 14.8 or 22.2 (22.2 or 29.7) grey
    levels against 18.7 (26.2): 14-20 % off."""
    rng = np.random.default_rng(4)
    bg = _background()
    model = BackgroundModel([np.clip(bg + 0.5, 0, 255).astype(np.uint8)] * 5, ForegroundConfig(rate=0.0))
    for _ in range(6):
        frame = np.clip(bg + rng.normal(0, sigma, bg.shape) + 0.5, 0, 255).astype(np.uint8)
        model.foreground(frame)
        assert model.threshold == pytest.approx(5 * 1.4826 * 1.2638 * sigma, rel=0.06)
