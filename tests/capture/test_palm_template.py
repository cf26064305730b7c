"""The palm found again by its appearance (capture.palm_template): known sub-pixel shifts."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.palm_template import PalmTemplate


def _palm_image(centre: tuple[float, float], radius: float = 20.0, gain: float = 1.0, offset: float = 0.0,
                size: int = 160) -> np.ndarray:
    """(size, size) uint8: a shaded disk (a palm lit from one side) on a smooth background, drawn
    analytically with 4x4 supersampling so that the centre is known to a small fraction of a pixel."""
    s = 4
    yy, xx = np.mgrid[0:size * s, 0:size * s]
    x = (xx + 0.5) / s - 0.5
    y = (yy + 0.5) / s - 0.5
    dx, dy = x - centre[0], y - centre[1]
    inside = dx ** 2 + dy ** 2 <= radius ** 2
    bg = 90 + 0.1 * x + 0.05 * y
    palm = 150 + 40 * dx / radius - 25 * dy / radius
    img = np.where(inside, palm, bg).reshape(size, s, size, s).mean(axis=(1, 3))
    return np.clip(gain * img + offset, 0, 255).astype(np.uint8)


@settings(max_examples=10, deadline=None)
@given(st.floats(-6.0, 6.0), st.floats(-6.0, 6.0))
def test_match_finds_the_shifted_palm_to_a_fraction_of_a_pixel(dx: float, dy: float) -> None:
    t = PalmTemplate()
    t.learn(_palm_image((80.3, 78.6)), np.array([80.3, 78.6]), 20.0, frame_no=0)
    truth = np.array([80.3 + dx, 78.6 + dy])
    m = t.match(_palm_image(tuple(truth)), np.array([80.0, 80.0]), 10.0, frame_no=1)
    assert m is not None and m.score > 0.95 and m.radius == 20.0
    assert np.hypot(*(m.centre - truth)) < 0.25


def test_match_ignores_exposure_gain_and_offset() -> None:
    t = PalmTemplate()
    t.learn(_palm_image((70.0, 90.0)), np.array([70.0, 90.0]), 20.0, frame_no=3)
    m = t.match(_palm_image((73.0, 88.0), gain=1.3, offset=-20), np.array([71.0, 89.0]), 8.0, frame_no=4)
    assert m is not None and np.hypot(*(m.centre - (73.0, 88.0))) < 0.25


def test_match_refuses_old_template_weak_match_and_the_border() -> None:
    t = PalmTemplate(max_age=5, min_score=0.8)
    img = _palm_image((80.0, 80.0))
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=1) is None       # nothing learnt
    t.learn(img, np.array([80.0, 80.0]), 20.0, frame_no=10)
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=15) is not None
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=16) is None      # too old
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=10) is None      # same frame
    flat = np.full_like(img, 90)
    flat[::3] = 120                                                              # stripes, no palm
    assert t.match(flat, np.array([80.0, 80.0]), 8.0, frame_no=11) is None
    assert t.match(img, np.array([20.0, 80.0]), 8.0, frame_no=11) is None       # the palm beyond reach


def test_wide_search_coarse_to_fine() -> None:
    """A search wider than the template (after a loss) goes through half resolution first and
    still ends at sub-pixel precision."""
    t = PalmTemplate()
    t.learn(_palm_image((50.0, 50.0), radius=15.0), np.array([50.0, 50.0]), 15.0, frame_no=0)
    m = t.match(_palm_image((101.4, 96.7), radius=15.0), np.array([60.0, 60.0]), 70.0, frame_no=2)
    assert m is not None and np.hypot(*(m.centre - (101.4, 96.7))) < 0.25


def test_learn_skips_a_patch_cut_by_the_border() -> None:
    t = PalmTemplate()
    t.learn(_palm_image((15.0, 80.0)), np.array([15.0, 80.0]), 20.0, frame_no=0)
    assert t.match(_palm_image((15.0, 80.0)), np.array([40.0, 80.0]), 8.0, frame_no=1) is None
    t.learn(_palm_image((60.0, 80.0)), np.array([60.0, 80.0]), 20.0, frame_no=0)
    m = t.match(_palm_image((62.0, 80.0)), np.array([60.0, 80.0]), 8.0, frame_no=1)
    assert m is not None and m.centre[0] == pytest.approx(62.0, abs=0.25)


def test_confirmed_template_lives_max_age_frames_from_its_last_confirmation() -> None:
    """A match the other view confirmed keeps the template usable for max_age frames from then
    (the patch is the one learnt: a confirmed match does not replace it); without confirmations
    it ends max_age frames after learning, and a pass backwards in time starts unconfirmed."""
    t = PalmTemplate(max_age=5)
    img = _palm_image((80.0, 80.0))
    t.learn(img, np.array([80.0, 80.0]), 20.0, frame_no=10)
    t.confirm(14)
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=19) is not None   # 5 after the confirm
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=20) is None       # 6 after it
    t.confirm(19)
    t.confirm(12)                                  # an older one changes nothing
    moved = t.match(_palm_image((83.0, 79.0)), np.array([81.0, 80.0]), 8.0, frame_no=24)
    assert moved is not None and np.hypot(*(moved.centre - (83.0, 79.0))) < 0.25
    assert t.match(img, np.array([80.0, 80.0]), 8.0, frame_no=25) is None
    back = PalmTemplate(max_age=5)
    back.learn(img, np.array([80.0, 80.0]), 20.0, frame_no=10)
    back.confirm(30)
    back.mirror_time(2 * 30 - 1)                   # frame f -> 59 - f: learnt at 49, confirmations dropped
    assert back.match(img, np.array([80.0, 80.0]), 8.0, frame_no=54) is not None
    assert back.match(img, np.array([80.0, 80.0]), 8.0, frame_no=55) is None


def test_backward_pass_counts_the_age_from_the_mirrored_learning_frame() -> None:
    """A template learnt (so confirmed) on the current frame F = 30: the backward copy's frame f
    is 2 F - 1 - f, the learning frame becomes 29 and the template lives 5 frames from there, not
    from an unmirrored confirmation at 30 (mirror_time resets it)."""
    img = _palm_image((80.0, 80.0))
    back = PalmTemplate(max_age=5)
    back.learn(img, np.array([80.0, 80.0]), 20.0, frame_no=30)
    back.mirror_time(2 * 30 - 1)
    assert back.match(img, np.array([80.0, 80.0]), 8.0, frame_no=34) is not None
    assert back.match(img, np.array([80.0, 80.0]), 8.0, frame_no=35) is None


def _noisy_palm(centre: tuple[float, float], sigma: float, seed: int) -> np.ndarray:
    """The shaded palm of :func:`_palm_image` under Gaussian noise of ``sigma`` grey levels: its
    correlation with the clean template falls (0.97 at 6, 0.76 at 24, 0.68 at 30) while the
    palm stays where it is drawn."""
    img = _palm_image(centre).astype(np.float64)
    img += sigma * np.random.default_rng(seed).standard_normal(img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_a_track_by_appearance_goes_on_at_the_keep_score() -> None:
    """Hysteresis: a match below min_score (0.8) but at least keep_score (0.6) is accepted on
    the frame after the template's match was paired; the chain of pairs carries it while the
    palm's look decays, at sub-pixel accuracy; a new search (the chain broken) needs min_score
    again."""
    path = [(80.0 + 0.7 * k, 80.0 - 0.4 * k) for k in range(6)]
    chained, alone = PalmTemplate(max_age=15), PalmTemplate(max_age=15)
    for t in (chained, alone):
        t.learn(_palm_image(path[0]), np.array(path[0]), 20.0, frame_no=0)
    scores = []
    for k in range(1, 6):
        img = _noisy_palm(path[k], 6.0 * k, seed=k)
        m = chained.match(img, np.array(path[k]), 20.0, frame_no=k)
        assert m is not None and np.hypot(*(m.centre - path[k])) < 0.5
        scores.append(m.score)
        chained.paired()
        got = alone.match(img, np.array(path[k]), 20.0, frame_no=k)
        assert (got is not None) == (m.score >= 0.8)
    assert scores[-1] < 0.7 and scores[0] > 0.95              # the chain ran below min_score
    # the chain broken (frame 6 not matched: the palm beyond reach), frame 7 needs min_score
    assert chained.match(_noisy_palm(path[5], 30.0, 5), np.array([20.0, 20.0]), 8.0, frame_no=6) is None
    assert chained.match(_noisy_palm(path[5], 30.0, 5), np.array(path[5]), 20.0, frame_no=7) is None
    # nor does a weak match just after learning start one (an abrupt change, not a slow decay)
    fresh = PalmTemplate()
    fresh.learn(_palm_image(path[0]), np.array(path[0]), 20.0, frame_no=0)
    assert fresh.match(_noisy_palm(path[4], 24.0, 4), np.array(path[4]), 20.0, frame_no=1) is None


def test_the_palm_inside_a_wide_search_wins_over_a_higher_score_on_its_edge() -> None:
    """The best correlation of the search lies on the score map's edge (a clean copy of the palm
    1 px beyond the window's reach: 0.96 there); the noisy palm inside (0.89) is still found: the
    best local maximum off the edge is taken instead of the search being given up, and the slope
    next to the edge (0.89 too) is no local maximum."""
    t = PalmTemplate()
    t.learn(_palm_image((50.0, 50.0), size=200), np.array([50.0, 50.0]), 20.0, frame_no=0)
    img = np.pad(_noisy_palm((70.0, 70.0), 16.0, seed=3), ((0, 40), (0, 40)), mode="edge")
    # reach 40 px about x = 90: patch centres 50..130; the clean palm at 131
    img[:, 100:] = _palm_image((131.0, 70.0), size=200)[:, 100:]
    m = t.match(img, np.array([90.0, 70.0]), 40.0, frame_no=1)
    assert m is not None and np.hypot(*(m.centre - (70.0, 70.0))) < 0.5
    assert 0.8 < m.score < 0.95
