"""``--segmentation auto`` (capture.segmentation_choice): it picks the tracker that works.

Ground truth: the synthetic scenes' 3-D palm centre. On the skin-toned forearm room the colour
tracker tracks nothing and the foreground one most visible frames (bench/results/tracking_arm.md);
on the old-style ball-of-skin scene the colour tracker tracks every visible frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from capture_scenes import scene
from test_arm_scene import _scene as arm_scene
from trajsig.capture.segmentation_choice import (
    CLEAR_AFTER,
    CLEAR_LEAD,
    choose_and_track,
    clearly_won,
    settled,
)
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo

from trajsig.cli import build_parser
from trajsig.commands.run import tracking_config


def _tracked_share(xyz: np.ndarray, visible: np.ndarray) -> float:
    return float(np.all(np.isfinite(xyz), axis=1)[visible].mean())


def test_auto_picks_foreground_on_the_skin_toned_forearm_scene() -> None:
    sc = arm_scene(room=True)
    vis = sc.visible.all(axis=1)
    auto = track_stereo(scene_stereo_source(sc), sc.rig)
    fg = track_stereo(scene_stereo_source(sc), sc.rig, StereoTrackingConfig(segmentation="foreground"))
    assert auto.segmentation == "foreground"
    assert "auto: foreground (more tracked pairs" in auto.segmentation_reason
    share = _tracked_share(auto.trajectory.xyz, vis)
    assert share >= _tracked_share(fg.trajectory.xyz, vis) and share >= 0.45
    ok = np.all(np.isfinite(auto.trajectory.xyz), axis=1)
    assert not ok[sc.truth.hidden].any()
    assert np.median(np.linalg.norm(auto.trajectory.xyz[ok] - sc.truth.xyz[ok], axis=1)) < 0.004


def test_auto_picks_colour_on_an_old_style_scene() -> None:
    sc = scene("short")
    res = track_stereo(scene_stereo_source(sc), sc.rig, StereoTrackingConfig(segmentation="auto"))
    assert res.segmentation == "colour"
    vis = ~sc.truth.hidden
    assert _tracked_share(res.trajectory.xyz, vis) >= 0.98
    ok = np.all(np.isfinite(res.trajectory.xyz), axis=1)
    rms = np.sqrt(np.mean(np.sum((res.trajectory.xyz[ok] - sc.truth.xyz[ok]) ** 2, axis=1)))
    assert rms < 0.003


def test_trial_prefix_grows_while_neither_tracker_tracks() -> None:
    """Three pairs are too few for either tracker to confirm a hand: the prefix doubles until one
    tracks (colour needs at least 6 pairs to detect). The winner then goes on: the result covers
    every pair once, the same track as the chosen tracker run on its own."""
    sc = scene("short")
    choice, res = choose_and_track(scene_stereo_source(sc), sc.rig, StereoTrackingConfig(), prefix=3)
    assert max(t.pairs for t in choice.trials) >= 6
    assert max(t.tracked for t in choice.trials) > 0
    assert res.n_frames == sc.config.n_frames
    alone = track_stereo(scene_stereo_source(sc), sc.rig, StereoTrackingConfig(segmentation=choice.chosen))
    np.testing.assert_array_equal(res.trajectory.xyz, alone.trajectory.xyz)


@pytest.mark.parametrize(("tracked", "recorded", "target", "expected"), [
    # (colour, foreground) tracked and recorded pairs so far, prefix
    ((41, 0), (53, 50), 90, True),     # foreground could reach 40 < 41 with the 40 pairs left
    ((41, 0), (53, 40), 90, False),    # 50 left: it still could pass
    ((0, 30), (40, 45), 90, False),    # foreground 30, colour could reach 50
    ((0, 51), (40, 60), 90, True),     # colour could reach 50 < 51
    ((5, 5), (90, 90), 90, False),     # a tie is decided by the epipolar error, not here
])
def test_trial_settled_only_when_the_other_cannot_catch_up(tracked, recorded, target, expected) -> None:
    assert settled(tracked, recorded, target) is expected


@pytest.mark.parametrize(("tracked", "recorded", "expected"), [
    # (colour, foreground) tracked and recorded pairs so far
    ((0, CLEAR_LEAD), (CLEAR_AFTER, CLEAR_AFTER + 10), True),        # colour found nothing in 30 pairs
    ((CLEAR_LEAD, 0), (CLEAR_AFTER + 5, CLEAR_AFTER), True),         # either way round
    ((0, CLEAR_LEAD), (CLEAR_AFTER - 1, CLEAR_AFTER + 10), False),   # not looked long enough
    ((0, CLEAR_LEAD), (0, CLEAR_AFTER + 10), False),                 # still buffering: nothing recorded
    ((1, CLEAR_LEAD + 20), (CLEAR_AFTER, CLEAR_AFTER), False),       # tracked one: left to settled()
    ((0, CLEAR_LEAD - 1), (CLEAR_AFTER, CLEAR_AFTER), False),        # the other does not track enough
])
def test_a_trial_that_tracks_nothing_beside_one_that_tracks_is_dropped(tracked, recorded, expected) -> None:
    assert clearly_won(tracked, recorded) is expected


def test_auto_watchers_see_every_pair_once_in_order() -> None:
    """A debug video (``on_frame``) sees each pair once, in order, after being told the choice,
    also for the pairs the winner tracked during the trial."""
    sc = scene("short")
    seen: list[int] = []
    told: list[str] = []

    def on_frame(fr, ol, orr, status) -> None:
        assert told, "the choice is told before the first pair is shown"
        seen.append(fr.index)

    choose_and_track(scene_stereo_source(sc), sc.rig, StereoTrackingConfig(), on_frame=on_frame,
                     on_choice=told.append, prefix=8)
    assert seen == list(range(sc.config.n_frames))
    assert len(told) == 1 and told[0].startswith("auto: ")


def test_cli_default_is_auto() -> None:
    argv = ["track", "--left", "l.avi", "--right", "r.avi", "--rig", "rig.yaml", "-o", "t.csv"]
    assert tracking_config(build_parser(argv).parse_args(argv)).segmentation == "auto"


def test_track_says_which_tracker_auto_chose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``trajsig track`` (default options, no ROI) on two videos of the old-style scene: one line on
    stderr names the chosen tracker and the trial figures; the track itself is colour's."""
    from trajsig.calibration.rig_io import save_rig

    from trajsig.cli import main
    from trajsig.demo import write_videos

    sc = scene("short")
    save_rig(sc.rig, tmp_path / "rig.yaml")
    left, right = write_videos(sc, tmp_path, 25.0)
    rc = main(["track", "--left", str(left), "--right", str(right), "--rig", str(tmp_path / "rig.yaml"),
               "-o", str(tmp_path / "t.csv"), "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("segmentation auto: "))
    # both track all 30 pairs (the foreground tracker's frame 0 by its backward pass): a tie,
    # which goes to colour
    assert line.startswith("segmentation auto: colour (same tracked pairs, colour preferred: colour tracked ")
    assert " of 30 first pairs" in line
