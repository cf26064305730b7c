"""Light frames of the foreground tracker (capture.fg_light, issue 12's speed): while the track is
confident the whole-frame work is skipped; any doubt brings the whole frame back at once, on the
same frame; a hand that jumps while frames are light is tracked on the frame of the jump, and one
that jumps farther (its window palm then on the forearm) within 2 frames (issue 12: re-acquisition
must not give up)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.fg_light import LightConfig
from trajsig.capture.fg_tracker import ForegroundTrackerConfig, ForegroundViewTracker
from trajsig.capture.foreground import BackgroundModel
from trajsig.capture.hand_region import PalmCandidate
from trajsig.capture.hand_scene import SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.status import TrackStatus
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo

JUMP_AT, SKIP, N = 24, 3, 40


class _Jumped:
    """An arm scene whose hand jumps between frames ``JUMP_AT - 1`` and ``JUMP_AT``: from there on,
    frame k shows the scene's frame k + ``skip`` (both views; with ``skip`` 3: 19 px = 1.2 palm
    radii in the left view, where the hand moves 1.6 px a frame before)."""

    def __init__(self, skip: int = SKIP) -> None:
        rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
        cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.2, duration=2.0),
                          n_frames=N + skip, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                          light_dir=(-0.3, -0.5, -0.8), n_distractors=0, supersample=2, seed=3)
        self.scene = ArmScene(rig, cfg, ArmConfig(rig_angle_deg=74.0, late_entry=0.0, skin_room=False))
        self.config = dataclasses.replace(cfg, n_frames=N)
        self.cameras = self.scene.cameras
        self.source_frame = np.array([k if k < JUMP_AT else k + skip for k in range(N)])

    @functools.cache  # noqa: B019 - one scene per test module
    def render(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        return self.scene.render(int(self.source_frame[k]))


@pytest.fixture(scope="module")
def jumped() -> _Jumped:
    return _Jumped()


def _track(sc: _Jumped, light: LightConfig, monkeypatch: pytest.MonkeyPatch
           ) -> tuple[np.ndarray, np.ndarray, dict[int, list[bool]]]:
    """Status and 3-D error (mm) per pair, and each view's light flags per frame (by tracker)."""
    flags: dict[int, list[bool]] = {}
    observe = ForegroundViewTracker.observe

    def spy(self: ForegroundViewTracker, img: np.ndarray | None) -> list:
        out = observe(self, img)
        flags.setdefault(id(self), []).append(self.light)
        return out

    monkeypatch.setattr(ForegroundViewTracker, "observe", spy)
    cfg = StereoTrackingConfig(segmentation="foreground", parallel_views=False,
                               foreground=ForegroundTrackerConfig(light=light))
    res = track_stereo(scene_stereo_source(sc), sc.scene.rig, cfg)
    err = 1000 * np.linalg.norm(res.trajectory.xyz - sc.scene.truth.xyz[sc.source_frame], axis=1)
    return res.trajectory.columns["status"], err, flags


def test_a_jump_during_light_frames_brings_the_whole_frame_back_on_that_frame(
        jumped: _Jumped, monkeypatch: pytest.MonkeyPatch) -> None:
    status, err, flags = _track(jumped, LightConfig(), monkeypatch)
    views = [f for f in flags.values() if len(f) == N]       # the two forward trackers
    assert len(views) == 2
    for f in views:
        # light frames were in use just before the jump (the whole-frame model and search skipped)
        assert f[JUMP_AT - 1] and sum(f[:JUMP_AT]) >= 6
        # the jump (1.2 palm radii off the prediction) is a doubt: the frame is redone as a whole
        # one, and the count of steady frames starts again (no light frame for light_after frames)
        assert not any(f[JUMP_AT:JUMP_AT + 4])
    # tracked on the frame of the jump and the next, at the palm
    assert status[JUMP_AT] == TrackStatus.TRACKED and status[JUMP_AT + 1] == TrackStatus.TRACKED
    assert err[JUMP_AT] < 5.0 and err[JUMP_AT + 1] < 5.0
    tracked = status == TrackStatus.TRACKED
    assert tracked.sum() >= N - 2 and np.sqrt(np.mean(err[tracked] ** 2)) < 3.0


@pytest.mark.parametrize(("skip", "light_after"), [(4, 3), (6, 0)])
def test_a_longer_jump_is_tracked_again_within_two_frames(skip: int, light_after: int,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A jump of 4 (light frames on) or 6 frames of motion (light frames off): 28 / 47 px in the
    left view, 54 / 63 px in the right one, where the forearm in the window about the prediction
    is seen wider than the palm (the palm edge-on), so the window's widest peak lies ~40 px down
    the forearm, and so does the whole frame's half-resolution palm while lost. Before the blob's
    second palm (:func:`capture.palm.palms_of_mask`, the peak within reach of the fingertips) the
    right view was lost for every frame after the jump ("not the blob's end")."""
    sc = _Jumped(skip)
    status, err, _ = _track(sc, LightConfig(light_after=light_after), monkeypatch)
    assert (status[:JUMP_AT] == TrackStatus.TRACKED).all()
    # back within 2 frames of the jump and tracked from there on, at the palm
    assert (status[JUMP_AT + 2:] == TrackStatus.TRACKED).all()
    assert np.all(err[JUMP_AT + 2:JUMP_AT + 12] < 6.0)
    tracked = np.flatnonzero(status == TrackStatus.TRACKED)
    assert np.sqrt(np.mean(err[tracked[tracked < JUMP_AT + 12]] ** 2)) < 3.0


def test_any_doubt_ends_confidence() -> None:
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (64, 64, 3), np.uint8) for _ in range(3)]
    t = ForegroundViewTracker(frames, ForegroundTrackerConfig())
    t._confident, t.n_lost = 5, 0
    assert t.confident and t.light_allowed(np.array([30.0, 30.0]))
    assert not t.light_allowed(None)                          # no prediction: whole frame
    t._frame_no, t._last_full = 10, 6                         # full_every 4: the model is due
    assert not t.light_allowed(np.array([30.0, 30.0]))
    t.count_commit(None, paired=False, confirmed=False)       # lost
    assert not t.confident
    t._confident, t._frame_no, t._last_full, t.scale = 5, 10, 9, 0.4   # 1 / scale not an integer:
    assert t.confident and not t.light_allowed(np.array([30.0, 30.0]))  # whole frames only


def test_skipped_frames_count_in_the_stillness_and_the_sampled_gain() -> None:
    rng = np.random.default_rng(1)
    bg = rng.integers(40, 200, (60, 80, 3), np.uint8)
    m = BackgroundModel([bg] * 3)
    m.foreground(bg)
    m.foreground(bg, frames=4)                                # 4 frames since the last call
    assert int(m._still.min()) == 4 and m.recently_changed((0, 0, 80, 60), 3) == 0.0
    # the gain sampled from a 2x frame (one pixel of each 2x2 block) is the gain of the frame
    full = np.repeat(np.repeat((bg * 0.8).astype(np.uint8), 2, axis=0), 2, axis=1)
    np.testing.assert_allclose(m.gain(full, step=2), m.gain((bg * 0.8).astype(np.uint8)), atol=1e-6)
    np.testing.assert_allclose(m.gain(full, step=2), 0.8, atol=0.01)


def test_skipped_frames_count_beside_a_moving_background_element() -> None:
    """Review rev12 F7: the stillness counts after skipped frames (a whole-frame update after light
    ones) with a background element that moves, then rests: where it left and where it arrived
    count 0 (changed), every other pixel the frames since the last update; once it rests its
    pixels count from there, and the changed fraction of its box follows."""
    rng = np.random.default_rng(3)
    bg = rng.integers(40, 200, (60, 80, 3), np.uint8)

    def square_at(x: int) -> np.ndarray:
        f = bg.copy()
        f[20:30, x:x + 10] = (30, 30, 230)
        return f

    m = BackgroundModel([bg] * 3)
    m.foreground(square_at(10))
    m.foreground(square_at(40), frames=4)                     # moved while 3 frames were light
    st = m._still.astype(int)
    assert (st[20:30, 10:20] == 0).all() and (st[20:30, 40:50] == 0).all()
    rest = np.ones(st.shape, bool)
    rest[20:30, 10:20] = rest[20:30, 40:50] = False
    assert (st[rest] == 4).all()
    assert m.recently_changed((40, 20, 10, 10), 3) == 1.0 and m.recently_changed((0, 40, 80, 20), 3) == 0.0
    m.foreground(square_at(40), frames=4)                     # it rests: 4 more frames, one update
    st = m._still.astype(int)
    assert (st[20:30, 40:50] == 4).all() and (st[20:30, 10:20] == 4).all() and (st[rest] == 8).all()
    assert m.recently_changed((40, 20, 10, 10), 3) == 0.0     # unchanged for 4 frames
    assert m.recently_changed((40, 20, 10, 10), 6) == 1.0     # ... but changed within 6
    assert m.recently_changed((0, 40, 80, 20), 6) == 0.0


def test_an_unreadable_frame_is_not_counted_as_a_skipped_one() -> None:
    """With light frames off, a frame the source could not read (``None``) leaves the whole-frame
    model as the old tracker left it: its still-pixel counts and frames seen advance by the frames
    actually read (review rev12 F1: the frame number advanced them by 2 after a ``None``)."""
    rng = np.random.default_rng(2)
    bg = rng.integers(40, 200, (64, 64, 3), np.uint8)
    cfg = ForegroundTrackerConfig(light=LightConfig(light_after=0))
    with_gap, without = ForegroundViewTracker([bg] * 3, cfg), ForegroundViewTracker([bg] * 3, cfg)
    for img in (bg, None, bg, bg):
        with_gap.observe(img)
    for img in (bg, bg, bg):
        without.observe(img)
    assert with_gap.small._n_seen == without.small._n_seen == 3
    np.testing.assert_array_equal(with_gap.small._still, without.small._still)
    assert int(with_gap.small._still.min()) == 2


@pytest.mark.parametrize(("doubt", "shift", "radius", "paired", "template", "confirmed"), [
    ("steady", 4.0, 10.0, True, False, False),               # 0.4 r off, same size: counts
    ("off the prediction", 6.0, 10.0, True, False, False),   # 0.6 r > steady_radii 0.5
    ("larger", 0.0, 12.5, True, False, False),               # 1.25 x > steady_size 1.2
    ("smaller", 0.0, 8.0, True, False, False),               # 1 / 1.25
    ("unpaired", 0.0, 10.0, False, False, False),            # no stereo pair this frame
    ("unconfirmed template", 0.0, 10.0, True, True, False),  # the other view did not vouch
    ("confirmed template", 0.0, 10.0, True, True, True),     # counts
])
def test_each_doubt_resets_the_steady_count(doubt: str, shift: float, radius: float, paired: bool,
                                            template: bool, confirmed: bool) -> None:
    """A commit counts as steady only when paired, a foreground palm or a confirmed template
    match, within 0.5 palm radii of the prediction and 1.2 x of the reference radius; anything
    else sets the count back to 0 (review rev12 F3)."""
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 255, (64, 64, 3), np.uint8) for _ in range(3)]
    t = ForegroundViewTracker(frames, ForegroundTrackerConfig())
    t._frame_no, t.n_lost, t._confident = 5, 0, 2
    t._history.extend([(3, np.array([30.0, 30.0])), (4, np.array([31.0, 30.0]))])  # predicts (32, 30)
    t._radii.extend([10.0] * 3)
    disk = np.ones((3, 3), np.uint8)
    cd = PalmCandidate(centre=np.array([32.0 + shift, 30.0]), radius=radius, area=300.0, arm=True,
                       box=(20, 20, 24, 24), blob=disk, hand=disk, blob_origin=(0, 0), entry=None,
                       from_template=template)
    t.count_commit(cd, paired=paired, confirmed=confirmed)
    assert t._confident == (3 if doubt in ("steady", "confirmed template") else 0), doubt
