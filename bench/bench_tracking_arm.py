"""Forearm scenes for ``bench/bench_tracking.py --scenes arm`` (see its docstring)."""

from __future__ import annotations

import os
import platform
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.hand_scene import SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.segmentation_choice import PREFIX_PAIRS
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import SEGMENTATIONS, StereoTrackingConfig, track_stereo
from trajsig.signature.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]

#: name, rig angle (deg), monochrome, skin-toned room, late entry (s), codec
SCENES = (
    ("colour, 74 deg, skin room, late entry", 74.0, False, True, 0.5, "MJPG"),
    ("colour, 74 deg, skin room, late entry", 74.0, False, True, 0.5, "mp4v"),
    ("colour, 80 deg, cluttered room", 80.0, False, False, 0.0, "MJPG"),
    ("grey, 74 deg, skin room", 74.0, True, True, 0.0, "MJPG"),
)
#: The long scene (like the user's recording: 378 pairs, hand entering one view after ~12 frames):
#: name, rig angle, monochrome, skin room, late entry (s), codec, pairs; the segmentations timed.
LONG_SCENE = ("colour, 74 deg, skin room, late entry, long", 74.0, False, True, 0.4, "MJPG", 378)
LONG_SEGMENTATIONS = ("auto", "foreground")


def _scene(angle: float, mono: bool, room: bool, late: float, n: int) -> ArmScene:
    rig = make_converging_rig(angle)
    cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.22, duration=n / 30),
                      n_frames=n, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                      light_dir=(-0.3, -0.5, -0.8), n_distractors=1, monochrome=mono, supersample=2,
                      occlusion=(int(0.7 * n), 4), seed=5)
    return ArmScene(rig, cfg, ArmConfig(rig_angle_deg=angle, late_entry=late, skin_room=room))


def _write(frames: Iterable, size: tuple[int, int], folder: Path, codec: str, mono: bool
           ) -> tuple[Path, Path]:
    """Both views' ``frames`` ((left, right) pairs of ``size`` = (w, h)) as two video files."""
    ext = "avi" if codec == "MJPG" else "mp4"
    paths = (folder / f"left.{ext}", folder / f"right.{ext}")
    w, h = size
    wrs = [cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*codec), 30.0, (w, h), not mono) for p in paths]
    for wr in wrs:
        wr.set(cv2.VIDEOWRITER_PROP_QUALITY, 90)
    for left, right in frames:
        wrs[0].write(left)
        wrs[1].write(right)
    for wr in wrs:
        wr.release()
    return paths


def _measure(sc: ArmScene, left: Path, right: Path, segmentation: str) -> dict[str, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    n = sum(1 for _ in StereoSource(open_source(left), open_source(right)))
    t_dec, c_dec = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    res = track_stereo(StereoSource(open_source(left), open_source(right)), sc.rig,
                       StereoTrackingConfig(segmentation=segmentation))
    t_trk, c_trk = time.perf_counter() - t0, time.process_time() - c0
    tj = res.trajectory
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    vis = sc.visible.all(axis=1)
    err = np.linalg.norm(tj.xyz - sc.truth.xyz, axis=1)
    good = ok & vis
    back = np.nan
    hidden = np.flatnonzero(sc.truth.hidden)
    if hidden.size and hidden[-1] + 1 < n:
        after = np.flatnonzero(ok[hidden[-1] + 1:])
        back = float(after[0] + 1) if after.size else np.inf
    return {"pairs": n, "visible": int(vis.sum()), "tracked": float(ok[vis].mean()) if vis.any() else np.nan,
            "rms_mm": 1000 * float(np.sqrt(np.mean(err[good] ** 2))) if good.any() else np.nan,
            "hidden_nan": bool(not ok[sc.truth.hidden].any()), "back": back, "ratio": t_trk / t_dec,
            "false": false_points(ok, vis),
            "ratio_cpu": c_trk / c_dec,
            "init": res.init_frame, "used": res.segmentation, "t_trk": t_trk, "c_trk": c_trk,
            "t_dec": t_dec, "c_dec": c_dec, "load": os.getloadavg()[0]}


def false_points(tracked: np.ndarray, visible: np.ndarray) -> int:
    """Tracked pairs (a 3-D point output) where the hand is NOT visible in both views: every such
    frame (before the hand enters a view, under the occluder, after it leaves), not only the
    occluder's.

    Parameters
    ----------
    tracked, visible : ndarray of bool, shape (N,)
        A finite 3-D point per pair; the palm inside the image and not hidden in both views.
    """
    return int(np.count_nonzero(tracked & ~visible))


def run_long_scene() -> list[tuple[str, str, str, dict[str, float]]]:
    """The long scene (:data:`LONG_SCENE`), rendered straight into its videos, with each of
    :data:`LONG_SEGMENTATIONS`: the rows of :func:`long_table`."""
    name, angle, mono, room, late, codec, n = LONG_SCENE
    sc = _scene(angle, mono, room, late, n)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        left, right = _write((sc.render(k) for k in range(n)), sc.rig.left.image_size, Path(tmp), codec, mono)
        for seg in LONG_SEGMENTATIONS:
            m = _measure(sc, left, right, seg)
            rows.append((name, codec, seg, m))
            print(name, codec, seg, m, flush=True)
    return rows


def long_table(rows: list[tuple[str, str, str, dict[str, float]]]) -> list[str]:
    """Markdown lines of the long scene's rows: coverage, accuracy and the absolute times."""
    lines = ["| scene | codec | segmentation (used) | pairs | visible in both | tracked of visible | "
             "3-D RMS, tracked (mm) | hidden NaN | false points | decoding wall / CPU (s) | "
             "tracking wall / CPU (s) | tracking / decoding, wall | same, CPU | load |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, codec, seg, m in rows:
        used = f" ({m['used']})" if seg == "auto" else ""
        lines.append(f"| {name} | {codec} | {seg}{used} | {m['pairs']} | {m['visible']} | "
                     f"{100 * m['tracked']:.0f} % | {m['rms_mm']:.2f} | "
                     f"{'yes' if m['hidden_nan'] else 'no'} | {m['false']} | "
                     f"{m['t_dec']:.2f} / {m['c_dec']:.2f} | "
                     f"{m['t_trk']:.1f} / {m['c_trk']:.1f} | "
                     f"{m['ratio']:.1f} | {m['ratio_cpu']:.1f} | {m['load']:.1f} |")
    return lines


def run_arm_scenes(n: int) -> int:
    rows = []
    cache: dict[tuple, tuple[ArmScene, list]] = {}
    for name, angle, mono, room, late, codec in SCENES:
        key = (angle, mono, room, late)
        if key not in cache:
            sc = _scene(angle, mono, room, late, n)
            cache[key] = (sc, [sc.render(k) for k in range(n)])
        sc, frames = cache[key]
        with tempfile.TemporaryDirectory() as tmp:
            left, right = _write(frames, sc.rig.left.image_size, Path(tmp), codec, mono)
            for seg in SEGMENTATIONS:
                m = _measure(sc, left, right, seg)
                rows.append((name, codec, seg, m))
                print(name, codec, seg, m, flush=True)
    lines = [
        "# Tracking on the forearm scenes (`bench/bench_tracking.py --scenes arm`)", "",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, OpenCV {cv2.__version__}; "
        f"{os.cpu_count()} cores shared with other jobs (load average {os.getloadavg()[0]:.1f} at the end).",
        f"Scenes (`capture/arm_scene.py`): 720x720, f ~ 650 px, both cameras 1 m from the work point, {n} "
        "frames at 30 fps; palm 9 x 10 cm with a forearm running out of the image and four fingers "
        "opening and closing; lighting flicker, white-balance and exposure drift, noise; one "
        "skin-coloured distractor; an occluding card for 4 frames at 70 % of the sequence. Truth: the "
        "3-D palm centre. Automatic initialisation (no ROI). Videos written by OpenCV's bundled FFmpeg: "
        "MJPG (AVI) and MPEG-4 Part 2 (`mp4v`, MP4); it cannot write H.264 here (no usable H.264 "
        "encoder: avc1/H264/X264 fail to open in .mp4/.mkv/.avi, see docs/capture.md), so H.264 "
        "input is not exercised. Decoding both videos and tracking them are timed back to back in "
        "the same run (wall clock and this process's CPU time).", "",
        "| scene | codec | segmentation (used) | pairs | visible in both | tracked of visible | "
        "3-D RMS, tracked (mm) | hidden NaN | false points | frames to come back after the card | "
        "tracking time / decoding time, wall | "
        "same, CPU | hand found at frame |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, codec, seg, m in rows:
        used = f" ({m['used']})" if seg == "auto" else ""
        lines.append(f"| {name} | {codec} | {seg}{used} | {m['pairs']} | {m['visible']} | "
                     f"{100 * m['tracked']:.0f} % | "
                     f"{m['rms_mm']:.2f} | {'yes' if m['hidden_nan'] else 'no'} | {m['false']} | "
                     f"{m['back']:.0f} | "
                     f"{m['ratio']:.1f} | {m['ratio_cpu']:.1f} | {m['init']} |")
    lines += ["", "Targets (issue 12): <= 3 mm colour, <= 5 mm grey, >= 98 % of visible frames tracked, "
              "hidden frames NaN, back within 2 frames, tracking <= 4 x decoding time; no false points "
              "(a 3-D point on a pair where the palm is not visible in both views: before it enters a "
              "view, under the card, outside the image).",
              "Segmentation `colour` is the default CamShift tracker (`capture/tracker.py`); `foreground` "
              "the experimental foreground-first palm tracker (`capture/fg_session.py`, "
              "`trajsig track --segmentation foreground`); `auto` (the default) tries both on the first "
              f"{PREFIX_PAIRS} pairs and uses the one that tracks more (`capture/segmentation_choice.py`); "
              "its extra cost is its tracking time over the chosen tracker's in the same scene.", ""]
    atomic_write_text(ROOT / "bench" / "results" / "tracking_arm.md", "\n".join(lines))
    return run_long()


def run_long() -> int:
    """The long scene alone (``--scenes arm-long``; also after ``--scenes arm``): writes
    ``bench/results/tracking_arm_long.md``."""
    name, _, _, _, late, codec, n = LONG_SCENE
    rows = run_long_scene()
    lines = ["# Tracking speed on a long forearm scene (`bench/bench_tracking.py --scenes arm-long`)", "",
             f"Machine: {platform.machine()}, Python {platform.python_version()}, OpenCV {cv2.__version__}; "
             f"{os.cpu_count()} cores shared with other jobs (load average in the last column, at the end "
             "of each row).",
             f"The scene of `--scenes arm` (`{name}`: 720x720, 74 deg toed-in rig, skin-toned room, the "
             f"hand entering one view after {late} s) over {n} pairs at 30 fps, {codec}, like the user's "
             "recording (378 pairs, no ROI): the same figure-eight sign drawn over the whole recording, "
             "so the hand moves 6 x slower than in the 60-pair scenes. `auto` (the default) runs both "
             f"trackers on the first {PREFIX_PAIRS} pairs at most, then only the one chosen: this is the "
             "ratio a user of `trajsig track` sees. Decoding both videos and tracking them timed back to "
             "back in the same run (wall clock and this process's CPU time, all threads).", "",
             *long_table(rows), "",
             "Target (issue 12): tracking wall time <= 4 x the time to decode both videos. False points: "
             "pairs given a 3-D point where the palm is not visible in both views (before the hand "
             "enters the right view, under the card, outside the image); target 0.", ""]
    atomic_write_text(ROOT / "bench" / "results" / "tracking_arm_long.md", "\n".join(lines))
    return 0
