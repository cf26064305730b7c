#!/usr/bin/env python3
"""A/B of the tracking-speed changes on the long forearm scene, in one process, sides alternating.

``--change light`` (session 12): ``old`` = the foreground tracker without light frames
(``LightConfig(light_after=0)``: every frame a whole one, the code before the change bit for bit),
``new`` = the defaults (:mod:`capture.fg_light`); the records differ (a value change), so each
side's coverage, RMS and false points against the scene's truth are printed too.
``--change once`` (session 13): ``old`` = each video decoded twice (the background pre-pass reads
it through from the file, ``StereoTrackingConfig(keep_decoded_mb=0)``) with FFmpeg's default 2
decoding threads per H.264 stream; ``new`` = the defaults (decoded once into a
``capture.frame_store.FrameStore``, 1 decoding thread per stream); the records must be the same
bit for bit (xyz compared too). The decoding timed for the ratio is then OpenCV's plain reader
(``cv2.VideoCapture`` with its defaults, both videos one after the other), as an outside check
would time it, the same for both sides.
``--change pool`` (the default, session 10):
``old``: OpenCV's thread pool left as it is (``StereoTrackingConfig(opencv_threads=None)``) and
connected components by OpenCV's default algorithm (``capture.blob_labels``' functions replaced
by ``cv2.connectedComponents*`` for that side, in the palm search and, since session 11, the
colour tracker's search); ``new``: the defaults. Each run decodes both
videos (timed) and then tracks them (timed), as ``bench/bench_tracking.py --scenes arm-long``
does; the records of the two sides are compared (statuses and areas must be equal). Prints one
line per run and a Markdown table of medians (paste into bench/results/tracking_arm_long.md).

``--records`` instead tracks every scene of ``bench/bench_tracking.py`` (the two 150-frame hand
scenes and the four 60-pair forearm scene videos) with both sides and every segmentation and
compares the records (statuses and areas equal, largest centre difference).

Usage: ``python bench/ab_tracking_speed.py [--change pool|light] [--segmentation foreground] [--repeats 4]
[--videos DIR]`` or ``python bench/ab_tracking_speed.py [--change ...] --records``
(``--videos``: a folder with ``left.*``/``right.*`` of the scene, e.g. an H.264 copy made with
ffmpeg; MJPG AVIs are rendered there when missing).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import trajsig.capture.blob_labels as blob_labels
import trajsig.capture.hand_region as hand_region
import trajsig.capture.palm as palm
import trajsig.capture.sources as sources
import trajsig.capture.tracker as colour_tracker
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.fg_light import LightConfig
from trajsig.capture.fg_tracker import ForegroundTrackerConfig
from trajsig.capture.hand_scene import HandScene, SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import SEGMENTATIONS, StereoTrackingConfig, track_stereo

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_tracking import write_videos
from bench_tracking_arm import LONG_SCENE, SCENES, _scene, _write

_NEW = (blob_labels.components, blob_labels.components_with_stats)
_OLD = (lambda m: cv2.connectedComponents(m, connectivity=8),
        lambda m: cv2.connectedComponentsWithStats(m, connectivity=8))


CHANGE = "pool"


def _side(name: str, segmentation: str) -> StereoTrackingConfig:
    if CHANGE == "once":
        sources.DECODER_THREADS = 1 if name == "new" else 2
        return StereoTrackingConfig(segmentation=segmentation, keep_decoded_mb=2048 if name == "new" else 0)
    if CHANGE == "light":
        light = LightConfig() if name == "new" else LightConfig(light_after=0)
        return StereoTrackingConfig(segmentation=segmentation,
                                    foreground=ForegroundTrackerConfig(light=light))
    palm.components, hand_region.components_with_stats = _NEW if name == "new" else _OLD
    colour_tracker.components_with_stats = hand_region.components_with_stats
    return StereoTrackingConfig(segmentation=segmentation, opencv_threads=1 if name == "new" else None)


def _plain_decode(*paths: Path) -> None:
    """Every frame of each video decoded by OpenCV's reader with its defaults, one after the other."""
    for p in paths:
        cap = cv2.VideoCapture(str(p))
        while cap.grab():
            cap.retrieve()
        cap.release()


def _accuracy(sc: object, xyz: np.ndarray) -> str:
    """Coverage of the visible pairs, 3-D RMS (mm) and false points of one run against the truth."""
    ok = np.all(np.isfinite(xyz), axis=1)
    vis = sc.visible.all(axis=1)
    err = 1000 * np.linalg.norm(xyz - sc.truth.xyz, axis=1)[ok & vis]
    return (f"{np.sum(ok & vis)}/{np.sum(vis)} visible tracked, RMS {np.sqrt(np.mean(err ** 2)):.2f} mm, "
            f"{np.sum(ok & ~vis)} false points")


def _compare(label: str, left: Path, right: Path, rig: object) -> bool:
    """Track one scene's videos with both sides and every segmentation; print the comparison."""
    ok = True
    for seg in SEGMENTATIONS:
        cols = {}
        for side in ("old", "new"):
            res = track_stereo(StereoSource(open_source(left), open_source(right)), rig, _side(side, seg))
            cols[side] = res.trajectory.columns
        a, b = cols["old"], cols["new"]
        same = all(np.array_equal(a[k], b[k]) for k in ("status", "area_left", "area_right", "conf_left",
                                                           "conf_right"))
        uv = [np.nanmax(np.abs(a[k] - b[k]), initial=0.0) for k in ("u_left", "v_left", "u_right", "v_right")
              if np.array_equal(np.isnan(a[k]), np.isnan(b[k]))]
        print(f"| {label} | {seg} | {int(np.sum(a['status'] == 0))} / {int(np.sum(b['status'] == 0))} | "
              f"{'yes' if same else 'NO'} | {max(uv) if len(uv) == 4 else float('nan'):.1e} |", flush=True)
        ok &= same
    return ok


def records() -> int:
    """``--records``: the bench scenes tracked by both sides (see the module docstring)."""
    print("| scene | segmentation | tracked pairs old / new | statuses, areas, confidences equal | "
          "largest centre difference (px) |")
    print("| --- | --- | --- | --- | --- |")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for name, mono in (("hand colour 150", False), ("hand monochrome 150", True)):
            rig = make_tm765_rig(seed=0)
            sc = HandScene(rig, SceneConfig(path=HandPath(shape="figure8", duration=150 / 25.0), n_frames=150,
                                            monochrome=mono, seed=7))
            folder = Path(tmp) / name.replace(" ", "_")
            folder.mkdir()
            ok &= _compare(name, *write_videos(sc, folder), rig)
        for name, angle, mono, room, late, codec in SCENES:
            sc = _scene(angle, mono, room, late, 60)
            folder = Path(tmp) / f"{angle}{mono}{room}{codec}"
            folder.mkdir()
            paths = _write((sc.render(k) for k in range(60)), sc.rig.left.image_size, folder, codec, mono)
            ok &= _compare(f"{name} {codec} 60", *paths, sc.rig)
    return 0 if ok else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--segmentation", default="foreground")
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--videos", type=Path)
    ap.add_argument("--records", action="store_true")
    ap.add_argument("--change", choices=("pool", "light", "once"), default="pool")
    args = ap.parse_args()
    global CHANGE
    CHANGE = args.change
    if args.records:
        return records()
    _, angle, mono, room, late, codec, n = LONG_SCENE
    sc = _scene(angle, mono, room, late, n)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.videos or Path(tmp)
        found = [sorted(folder.glob(f"{v}.*")) for v in ("left", "right")]
        if all(found):
            left, right = found[0][0], found[1][0]
        else:
            folder.mkdir(parents=True, exist_ok=True)
            frames = (sc.render(k) for k in range(n))
            left, right = _write(frames, sc.rig.left.image_size, folder, codec, mono)
        runs: dict[str, list[tuple[float, ...]]] = {"old": [], "new": []}
        status: dict[str, np.ndarray] = {}
        for i in range(args.repeats):
            for side in ("old", "new") if i % 2 == 0 else ("new", "old"):
                cfg = _side(side, args.segmentation)
                t0, c0 = time.perf_counter(), time.process_time()
                if CHANGE == "once":
                    _plain_decode(left, right)
                else:
                    sum(1 for _ in StereoSource(open_source(left), open_source(right)))
                td, cd = time.perf_counter() - t0, time.process_time() - c0
                t0, c0 = time.perf_counter(), time.process_time()
                res = track_stereo(StereoSource(open_source(left), open_source(right)), sc.rig, cfg)
                tt, ct = time.perf_counter() - t0, time.process_time() - c0
                cols = res.trajectory.columns
                more = [*res.trajectory.xyz.T, cols["u_left"], cols["u_right"]] if CHANGE == "once" else []
                st = np.stack([cols["status"], cols["area_left"], cols["area_right"], *more])
                if side in status and not np.array_equal(status[side], st, equal_nan=True):
                    print(f"warning: two {side} runs differ in status/areas", flush=True)
                status[side] = st
                load = os.getloadavg()[0]
                runs[side].append((td, cd, tt, ct, load))
                print(f"{side}: decoding {td:.2f} s wall / {cd:.2f} s CPU, tracking {tt:.2f} / {ct:.2f}, "
                      f"ratio {tt / td:.1f} wall / {ct / cd:.1f} CPU, {int(np.sum(cols['status'] == 0))} "
                      f"tracked, {_accuracy(sc, res.trajectory.xyz)}, load {load:.1f}", flush=True)
    same = np.array_equal(status["old"], status["new"], equal_nan=True)
    what = "status, areas, xyz and u" if CHANGE == "once" else "status and areas"
    print(f"\n{what} the same on both sides: {'yes' if same else 'NO'}"
          f"{' (a value change: see the accuracy above)' if CHANGE == 'light' else ''}\n")
    print("| side | runs | decoding wall / CPU (s) | tracking wall / CPU (s) | tracking / decoding, wall | "
          "same, CPU | load |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for side, rows in runs.items():
        a = np.array(rows)
        td, cd, tt, ct = np.median(a[:, :4], axis=0)
        print(f"| {side} | {len(a)} | {td:.2f} / {cd:.2f} | {tt:.1f} / {ct:.1f} | "
              f"{np.median(a[:, 2] / a[:, 0]):.1f} | {np.median(a[:, 3] / a[:, 1]):.1f} | "
              f"{a[:, 4].min():.1f}-{a[:, 4].max():.1f} |")
    return 0 if same or CHANGE == "light" else 1


if __name__ == "__main__":
    sys.exit(main())
