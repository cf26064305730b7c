"""The second-palm size gate of the foreground tracker's candidate ranking
(capture.candidate_checks.CandidateChecks._ranked / _palm_sized, review rev13 F3).

A blob's second palm (:func:`capture.palm.palms_of_mask`: the peak within reach of its far end) is
chosen over the blob's widest part, so it must have the palm's own size: within
``second_palm_size`` (1.25) x either way of the running reference radius, or, with no reference
(lost for long), of the median of every palm radius paired so far. A blob's first palm only has to
lie in the wider ``radius_band`` (0.65-1.5 x the reference) / ``size_memory_band`` (0.5-2.0 x the
median). Every radius below lies inside those wider bands, so only the second-palm gate can drop a
candidate here."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from trajsig.capture.fg_tracker import ForegroundTrackerConfig, ForegroundViewTracker
from trajsig.capture.hand_region import PalmCandidate, palm_candidates
from trajsig.capture.palm import HAND_REACH_RADII

REF = 20.0                               # the running reference palm radius (px)
PRED = np.array([80.0, 60.0])            # the predicted palm centre (px)
H, W = 120, 160


def _desk(seed: int, square: bool = False) -> np.ndarray:
    """(120, 160) grey desk with noise; ``square``: a bright 60 x 60 px square at (50..110,
    30..90), i.e. about PRED (it changed there: the candidates' boxes moved)."""
    img = np.full((H, W), 100.0)
    if square:
        img[30:90, 50:110] = 170.0
    img += np.random.default_rng(seed).normal(0.0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _cand(offset: tuple[float, float], radius: float, second: bool) -> PalmCandidate:
    """A palm candidate ``offset`` (px) from PRED with palm radius ``radius`` (px)."""
    c = PRED + np.asarray(offset, float)
    r = round(radius)
    box = (int(c[0]) - r, int(c[1]) - r, 2 * r, 2 * r)
    disk = np.ones((2 * r, 2 * r), np.uint8)
    return PalmCandidate(centre=c, radius=float(radius), area=float(np.pi * radius ** 2), arm=True, box=box,
                         blob=disk, hand=disk, blob_origin=box[:2], entry=None, second=second)


def _tracking(ref: float = REF, config: ForegroundTrackerConfig | None = None) -> ForegroundViewTracker:
    """A tracker on the hand (no lost frame) with the reference radius ``ref`` (15 palms of it)."""
    trk = ForegroundViewTracker([_desk(s) for s in range(4)], *([config] if config else []))
    trk._radii.extend([ref] * 15)
    trk.n_lost = 0
    assert trk.reference_radius == ref
    return trk


def _ranked(trk: ForegroundViewTracker, cands: list[PalmCandidate], pred: np.ndarray | None,
            ref: float) -> list[PalmCandidate]:
    trk._rejected.clear()
    trk._rejected_palms = []
    return trk._ranked(cands, pred, ref)


def test_the_default_gate_is_1_25() -> None:
    """The ratios below straddle the default factor (1.1 < 1.25 < 1.3); the band of a blob's first
    palm holds all of them."""
    c = ForegroundTrackerConfig()
    assert c.second_palm_size == 1.25
    assert c.radius_band[0] < 1 / 1.3 and c.radius_band[1] > 1.3
    assert c.size_memory_band[0] < 1 / 1.3 and c.size_memory_band[1] > 1.3


@pytest.mark.parametrize("ratio", [1.3, 1 / 1.3])
def test_a_second_palm_off_the_palm_size_is_rejected(ratio: float) -> None:
    """A second palm 1.3 x (or 1 / 1.3 x) the reference, 5 px from the prediction, is rejected
    for its size (one "size" rejection, its (x, y, r) in the rejected palms); the same candidate
    as a blob's first palm is kept (0.65-1.5 x band)."""
    trk = _tracking()
    second = _cand((3.0, 4.0), ratio * REF, second=True)
    assert _ranked(trk, [second], PRED, REF) == []
    assert trk._rejected == {"size": 1}
    assert trk._rejected_palms == [(83.0, 64.0, pytest.approx(ratio * REF))]
    first = _cand((3.0, 4.0), ratio * REF, second=False)
    assert _ranked(trk, [first], PRED, REF) == [first]
    assert not trk._rejected


@pytest.mark.parametrize("ratio", [1.1, 1 / 1.1])
def test_a_palm_sized_second_palm_is_kept_and_ranked_by_the_prediction(ratio: float) -> None:
    """A second palm 1.1 x (or 1 / 1.1 x) the reference is kept, and ranked before a blob's wider
    first palm (1.45 x, within its band) that lies farther from the prediction (40 px against
    5 px): the ranking is by distance alone."""
    trk = _tracking()
    widest = _cand((0.0, 40.0), 1.45 * REF, second=False)
    second = _cand((3.0, 4.0), ratio * REF, second=True)
    assert _ranked(trk, [widest, second], PRED, REF) == [second, widest]
    assert not trk._rejected


def test_a_second_palm_at_1_3_leaves_the_other_candidate_first() -> None:
    """The case the gate is for (the 80 deg cluttered room): a blob widened by a piece of the scene,
    its second palm as wide as the widened blob (1.3 x). Without the gate that second palm, the
    nearest, would head the ranking; with it the other candidate does."""
    trk = _tracking()
    other = _cand((0.0, 30.0), 1.0 * REF, second=False)
    second = _cand((3.0, 4.0), 1.3 * REF, second=True)
    assert _ranked(trk, [other, second], PRED, REF) == [other]
    assert trk._rejected == {"size": 1}


@pytest.mark.parametrize(("ratio", "kept"), [(1.3, False), (1 / 1.3, False), (1.1, True), (1 / 1.1, True)])
def test_without_a_reference_the_gate_is_about_the_median_paired_size(ratio: float, kept: bool) -> None:
    """Lost for long (no reference, no prediction: searching), the second palm's size is gated
    about the median of every palm radius paired so far (REF here; the band of a first palm,
    0.5-2.0 x that median, holds every ratio). The candidates lie where the frame changed, so the
    stillness test (searching) passes."""
    trk = ForegroundViewTracker([_desk(s) for s in range(4)])
    trk._sizes.extend([0.9 * REF, REF, 1.1 * REF])      # median REF
    for k in range(3):                                  # the square appears, stays 2 frames
        trk.observe(_desk(10 + k, square=k > 0))
        trk.commit(None)
    assert trk.n_lost > 2 and not np.isfinite(trk.reference_radius)
    second = _cand((3.0, 4.0), ratio * REF, second=True)
    assert trk.motion(second) >= trk.config.min_motion
    got = _ranked(trk, [second], None, trk.reference_radius)
    assert got == ([second] if kept else [])
    assert trk._rejected == ({} if kept else {"size": 1})
    first = _cand((3.0, 4.0), ratio * REF, second=False)
    assert _ranked(trk, [first], None, trk.reference_radius) == [first]


def test_a_second_palm_before_any_paired_size_is_not_gated() -> None:
    """Before the first paired palm (no reference, no paired size) any size passes the gate (the
    first palm's band is open too)."""
    trk = ForegroundViewTracker([_desk(s) for s in range(4)])
    assert trk._palm_sized(3.0 * REF, float("nan")) and trk._palm_sized(REF / 3.0, float("nan"))
    trk._sizes.append(REF)
    assert not trk._palm_sized(3.0 * REF, float("nan")) and trk._palm_sized(REF, float("nan"))


def test_the_gate_follows_the_configured_factor() -> None:
    """``second_palm_size`` = 1.4: a second palm at 1.3 x the reference is kept, at 1.45 x not."""
    trk = _tracking(config=ForegroundTrackerConfig(second_palm_size=1.4))
    assert _ranked(trk, [_cand((3.0, 4.0), 1.3 * REF, True)], PRED, REF) != []
    assert _ranked(trk, [_cand((3.0, 4.0), 1.45 * REF, True)], PRED, REF) == []
    assert _ranked(trk, [_cand((3.0, 4.0), REF / 1.45, True)], PRED, REF) == []


def _widened_blob(base: int, piece: int) -> np.ndarray:
    """(240, 240) uint8 foreground at full resolution: the palm (a disk of radius 14 px about
    (120, 100)) with its forearm (15 px wide) down to the bottom border, closed there into a base of
    radius ``base`` px (a forearm seen along its outline on a desk of its colour); ``piece`` > 0: a
    piece of the scene (a disk of that radius about (128, 74)) joined to the blob beyond the palm,
    as in the 80 deg cluttered room where it widens the blob's far end."""
    m = np.zeros((240, 240), np.uint8)
    cv2.rectangle(m, (113, 100), (127, 239), 1, -1)
    cv2.circle(m, (120, 100), 14, 1, -1)
    cv2.circle(m, (120, 239 - base), base, 1, -1)
    if piece:
        cv2.circle(m, (128, 74), piece, 1, -1)
    return m


def test_a_blob_widened_beyond_the_palm_gives_no_palm_off_by_its_width() -> None:
    """Mask to ranking (:func:`capture.hand_region.palm_candidates` with the tracker's hand reach,
    then the ranking): the palm (radius 14 px) tracked at (120, 100), its blob closed into a wide
    base (radius 34 px, 2.4 x: outside the first palm's band) and widened beyond the palm by a piece
    of the scene (radius 19 px). The blob's second palm is then the piece: 1.36 x the palm, 28 px
    off it, within the jump gate (3 radii). The gate drops it (the view is lost this frame, rather
    than paired 28 px off); without the gate it heads the ranking."""
    trk = _tracking(14.0)
    truth = np.array([120.0, 100.0])
    cands = palm_candidates(_widened_blob(34, 19), (0, 0), 1.0, hand_reach=HAND_REACH_RADII)
    assert [c.second for c in cands] == [False, True]
    assert cands[0].radius == pytest.approx(34.0, abs=0.5)                 # the base
    piece = cands[1]
    assert piece.radius / 14.0 == pytest.approx(1.36, abs=0.01)
    assert 27.0 < np.hypot(*(piece.centre - truth)) < 3.0 * 14.0
    assert _ranked(trk, cands, truth, 14.0) == []
    assert trk._rejected == {"size": 2}


def test_a_blob_with_the_palm_as_its_second_palm_keeps_it() -> None:
    """The same blob with a smaller base (radius 24 px) and no piece of the scene: the second palm
    is the palm itself (radius 14 px, within 0.5 px of (120, 100)); the gate keeps it and it heads
    the ranking (the base, 1.7 x, lies outside the first palm's band)."""
    trk = _tracking(14.0)
    truth = np.array([120.0, 100.0])
    cands = palm_candidates(_widened_blob(24, 0), (0, 0), 1.0, hand_reach=HAND_REACH_RADII)
    assert [c.second for c in cands] == [False, True]
    got = _ranked(trk, cands, truth + np.array([2.0, 3.0]), 14.0)
    assert len(got) == 1 and got[0].second
    assert np.hypot(*(got[0].centre - truth)) < 0.5 and got[0].radius == pytest.approx(14.0, abs=0.5)
