#!/usr/bin/env python3
"""Tracking throughput benchmark: stereo pairs per second at 768x576, decoding included.

Renders synthetic hand scenes (colour and monochrome) once into two MJPG AVI files each, then
times ``track_stereo`` over the two video files (FFmpeg decoding, CamShift in both views, epipolar
check, triangulation). Also reports decode-only throughput, the accuracy on the decoded (JPEG
compressed) frames, and the peak resident memory for a short and a 3x longer stream (streaming:
memory must not grow with the length). Writes ``bench/results/tracking.md``.

Usage: ``python bench/bench_tracking.py [--frames 150] [--repeats 3]``. Targets: >= 100 pairs/s, and
tracking time <= 4 x decoding time (both measured in the same run, wall clock and CPU).
``--scenes arm`` instead runs the forearm scenes (:mod:`capture.arm_scene`: forearm to the border,
opening fingers, skin-toned room, white-balance drift, toed-in wide-baseline rigs, late entry, an
occluder) written as MJPG AVI and MPEG-4 (mp4v) MP4, and writes ``bench/results/tracking_arm.md``
(accuracy against the 3-D palm centre, coverage, hidden frames, tracking time vs decoding time),
then the long scene (378 pairs, like the user's recording) into ``bench/results/tracking_arm_long.md``;
``--scenes arm-long`` runs the long scene alone.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from trajsig.calibration.projection import to_right
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.hand_scene import HandScene, SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import track_stereo
from trajsig.signature.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]


def write_videos(scene: HandScene, folder: Path, loops: int = 1) -> tuple[Path, Path]:
    """Both views as MJPG AVI files (quality 95), the scene repeated ``loops`` times."""
    paths = (folder / "left.avi", folder / "right.avi")
    w, h = scene.cameras[0].image_size
    colour = not scene.config.monochrome
    wrs = [cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), scene.config.fps, (w, h), colour)
           for p in paths]
    for wr in wrs:
        wr.set(cv2.VIDEOWRITER_PROP_QUALITY, 95)
    frames = [scene.render(k) for k in range(scene.config.n_frames)]
    for _ in range(loops):
        for left, right in frames:
            wrs[0].write(left)
            wrs[1].write(right)
    for wr in wrs:
        wr.release()
    return paths


def palm_visible(scene: HandScene) -> np.ndarray:
    """(N, 2) bool per frame and view: the palm centre in front of the camera, at least one palm
    radius inside the image and not hidden by the card (the rule of ``ArmScene.visible``)."""
    rig = scene.rig
    uv = (scene.truth.uv_left, scene.truth.uv_right)
    xyz_cam = (scene.truth.xyz, to_right(rig, scene.truth.xyz))
    vis = np.zeros((len(scene.truth.xyz), 2), bool)
    for v, cam in enumerate(scene.cameras):
        w, h = cam.image_size
        m = scene.truth.radius_px[:, v]
        vis[:, v] = ((xyz_cam[v][:, 2] > 0.1) & (uv[v][:, 0] > m) & (uv[v][:, 0] < w - 1 - m)
                     & (uv[v][:, 1] > m) & (uv[v][:, 1] < h - 1 - m) & ~scene.truth.hidden)
    return vis


def time_tracking(left: Path, right: Path, rig, repeats: int) -> tuple[dict[str, float], object]:
    """Best-of-``repeats`` per-pair times (s) of decoding both videos and of tracking them, wall
    clock and CPU (this process), measured back to back in the same run; and the last result."""
    best = {"dec_wall": np.inf, "dec_cpu": np.inf, "trk_wall": np.inf, "trk_cpu": np.inf}
    res = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        n = sum(1 for _ in StereoSource(open_source(left), open_source(right)))
        best["dec_wall"] = min(best["dec_wall"], (time.perf_counter() - t0) / n)
        best["dec_cpu"] = min(best["dec_cpu"], (time.process_time() - c0) / n)
        t0, c0 = time.perf_counter(), time.process_time()
        res = track_stereo(StereoSource(open_source(left), open_source(right)), rig)
        best["trk_wall"] = min(best["trk_wall"], (time.perf_counter() - t0) / res.n_frames)
        best["trk_cpu"] = min(best["trk_cpu"], (time.process_time() - c0) / res.n_frames)
    return best, res


def peak_rss_mb(left: Path, right: Path, rig_seed: int) -> float:
    """Peak RSS (MB, VmHWM of /proc; ru_maxrss would include the parent's peak across exec) of a
    fresh process tracking the two videos."""
    code = (
        "from trajsig.calibration.synthetic import make_tm765_rig;"
        "from trajsig.capture.sources import StereoSource, open_source;"
        "from trajsig.capture.stereo_tracking import track_stereo;"
        f"r=track_stereo(StereoSource(open_source({str(left)!r}),open_source({str(right)!r})),"
        f"make_tm765_rig(seed={rig_seed}));"
        "hwm=[l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1];"
        "print(int(hwm)/1024, r.n_frames)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenes", choices=("hand", "arm", "arm-long"), default="hand")
    args = ap.parse_args()
    if args.scenes == "arm":
        from bench_tracking_arm import run_arm_scenes

        return run_arm_scenes(args.frames if args.frames != 150 else 60)
    if args.scenes == "arm-long":
        from bench_tracking_arm import run_long

        return run_long()
    rows, mem_rows = [], []
    for name, mono in (("colour", False), ("monochrome", True)):
        rig = make_tm765_rig(seed=0)
        sc = HandScene(rig, SceneConfig(path=HandPath(shape="figure8", duration=args.frames / 25.0),
                                        n_frames=args.frames, monochrome=mono, seed=7))
        with tempfile.TemporaryDirectory() as tmp:
            left, right = write_videos(sc, Path(tmp))
            tm, res = time_tracking(left, right, rig, args.repeats)
            tj = res.trajectory
            e = np.linalg.norm(tj.xyz - sc.truth.xyz, axis=1)
            rms = 1000 * float(np.sqrt(np.nanmean(e[tj.valid] ** 2)))
            # pairs given a 3-D point where the palm is not visible in both views (any frame)
            false = int(np.count_nonzero(tj.valid & ~palm_visible(sc).all(axis=1)))
            rows.append((name, args.frames, tm, 100 * tj.n_valid / len(tj), rms, false))
            m1 = peak_rss_mb(left, right, 0)
        with tempfile.TemporaryDirectory() as tmp:
            left3, right3 = write_videos(sc, Path(tmp), loops=3)
            m3 = peak_rss_mb(left3, right3, 0)
        mem_rows.append((name, args.frames, m1, 3 * args.frames, m3))
        print(f"{name}: tracking {1 / tm['trk_wall']:.0f} pairs/s wall, {1 / tm['trk_cpu']:.0f} per CPU-s; "
              f"decoding {1 / tm['dec_wall']:.0f} pairs/s wall, {1 / tm['dec_cpu']:.0f} per CPU-s; "
              f"ratio {tm['trk_wall'] / tm['dec_wall']:.1f} wall, {tm['trk_cpu'] / tm['dec_cpu']:.1f} CPU; "
              f"{rows[-1][3]:.1f}% tracked, RMS {rms:.2f} mm; peak RSS {m1:.0f} MB / {m3:.0f} MB")
    lines = [
        "# Tracking throughput (`bench/bench_tracking.py`)",
        "",
        f"Machine: {platform.machine()}, {platform.processor() or 'cpu'}, "
        f"Python {platform.python_version()}, "
        f"OpenCV {cv2.__version__}; {os.cpu_count()} cores shared with other jobs (load average "
        f"{os.getloadavg()[0]:.1f} at the end of the run), best of {args.repeats}.",
        "Input: synthetic 768x576 hand scenes (figure-eight sign, hand ~1 m, baseline 0.2 m, "
        "cluttered background, 2 skin-coloured distractors, flicker, noise) written as two MJPG AVI "
        "files (quality 95). Timing includes FFmpeg decoding of both streams, automatic "
        "initialisation, CamShift in both views, epipolar check and triangulation.",
        "",
        "| scene | pairs | tracking, wall (pairs/s) | tracking, per CPU-s | decoding, wall (pairs/s) | "
        "decoding, per CPU-s | tracking / decoding time, wall | tracking / decoding, CPU | tracked | "
        "3-D RMS on decoded frames (mm) | false points |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, n, tm, trk, rms, false in rows:
        lines.append(f"| {name} | {n} | {1 / tm['trk_wall']:.0f} | {1 / tm['trk_cpu']:.0f} | "
                     f"{1 / tm['dec_wall']:.0f} | {1 / tm['dec_cpu']:.0f} | "
                     f"{tm['trk_wall'] / tm['dec_wall']:.1f} | {tm['trk_cpu'] / tm['dec_cpu']:.1f} | "
                     f"{trk:.1f} % | {rms:.2f} | {false} |")
    lines += ["", "Targets: >= 100 pairs/s (4x the 25 fps source rate); tracking time <= 4 x the time to "
              "decode both videos (issue 12; decoding is measured in the same run, just before); "
              "no false points (pairs given a 3-D point where the palm is not visible in both views: "
              "under the card, outside an image). "
              "Decoding runs in one prefetch thread "
              "per stream (OpenCV releases the GIL), so wall-clock throughput can exceed the "
              "per-CPU-second figure on an idle multi-core machine; on a loaded shared machine it "
              "falls below it.", "",
              "Peak resident memory of a fresh process (streaming: no per-video buffers):", "",
              "| scene | pairs | peak RSS (MB) | pairs | peak RSS (MB) |", "| --- | --- | --- | --- | --- |"]
    for name, n1, m1, n3, m3 in mem_rows:
        lines.append(f"| {name} | {n1} | {m1:.0f} | {n3} | {m3:.0f} |")
    lines.append("")
    atomic_write_text(ROOT / "bench" / "results" / "tracking.md", "\n".join(lines))
    return 0


if __name__ == "__main__":
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    sys.exit(main())
