#!/usr/bin/env python3
"""Real stereo rig: BYU ECEn 631 "baseball catcher" (``../shared/data/stereo_video/byu_baseball``).

1. ``trajsig calibrate`` on its 32 checkerboard pairs (10x7 inner corners, 3.88 in squares):
   RMS, baseline, views used, against the repository's own calibration (``params/``, read with
   ``trajsig rig``; baseline about 19.8 in).
2. ``trajsig track`` on the two pitches with the given calibration: how many frames the ball is
   tracked in, and where tracked, triangulated depth vs depth from the ball's apparent size
   (2.9 in diameter: Z = f D / d, d = 2 sqrt(area / pi)).

Writes ``bench/results/byu_baseball.md``. Usage: ``python bench/bench_byu.py``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from trajsig.calibration.rig_io import load_rig
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.cli import main as cli

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "stereo_video" / "byu_baseball"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/stereo_video/byu_baseball")
BALL_IN = 2.9


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = cli(argv)
    return rc, err.getvalue().strip()


def main() -> int:
    lines = ["# BYU baseball stereo rig (`bench/bench_byu.py`)", "",
             f"Machine: {platform.machine()}, Python {platform.python_version()}, OpenCV {cv2.__version__}.",
             "Data: BYU ECEn 631 baseball-catcher rig (davelindell/RoboticVision @ 8ce549c, "
             "joebobs0n/EE631 @ 9b88e2a; course material, see SOURCE.txt), 640x480 grey.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        t0 = time.perf_counter()
        rc, msg = _run(["calibrate", "--left", str(DATA / "calibration_images" / "L*.bmp"), "--right",
                        str(DATA / "calibration_images" / "R*.bmp"), "--board", "10x7", "--square", "3.88",
                        "-o", str(t / "cal.yaml"), "--report", str(t / "cal.json"), "--quiet"])
        dt = time.perf_counter() - t0
        par = DATA / "params"
        rc2, msg2 = _run(["rig", "--left-camera", str(par / "l_camera.yml"), "--right-camera",
                          str(par / "r_camera.yml"), "--params", str(par / "cal_params.yml"),
                          "--size", "640x480", "-o", str(t / "given.yaml")])
        if rc or rc2:
            print(msg, msg2, file=sys.stderr)
            return 1
        rep = json.loads((t / "cal.json").read_text())
        ours, given = load_rig(t / "cal.yaml"), load_rig(t / "given.yaml")
        ang = np.degrees(np.arccos(np.clip((np.trace(ours.R.T @ given.R) - 1) / 2, -1, 1)))
        lines += ["## Calibration from the board images", "",
                  "| | ours (`trajsig calibrate`) | repository's calibration |", "| --- | --- | --- |",
                  f"| stereo RMS (px) | {rep['rms_stereo_px']:.3f} | n/a |",
                  f"| baseline (in) | {ours.baseline:.3f} | {given.baseline:.3f} |",
                  f"| fx left / right (px) | {ours.left.fx:.1f} / {ours.right.fx:.1f} | "
                  f"{given.left.fx:.1f} / {given.right.fx:.1f} |",
                  f"| pairs used | {rep['n_used']} of {rep['n_views']} | 32 |", "",
                  f"Rotation between the two R: {ang:.3f} deg; calibration wall time {dt:.0f} s.", ""]
        lines += ["## Ball tracking with the repository's calibration", "",
                  "| sequence | pairs | ball in view (SOURCE.txt) | tracked pairs | "
                  "median abs(Z_tri - Z_size) / Z_size |",
                  "| --- | --- | --- | --- | --- |"]
        for seq, pat, fps, vis in (("practice_pitch", "1{}*.jpg", "60", "11-38"),
                                   ("ball (Ball8)", "Ball8{}*.bmp", "30", "21-28")):
            folder = DATA / ("practice_pitch" if seq == "practice_pitch" else "ball")
            out = t / f"{folder.name}.csv"
            rc, msg = _run(["track", "--left", str(folder / pat.format("L")), "--right",
                            str(folder / pat.format("R")), "--rig", str(t / "given.yaml"), "-o", str(out),
                            "--fps", fps, "--no-progress"])
            if rc:
                lines.append(f"| {seq} | - | {vis} | failed: {msg.splitlines()[-1]} | - |")
                continue
            tj = load_trajectory(out)
            ok = np.all(np.isfinite(tj.xyz), axis=1)
            rel = "-"
            if ok.any():
                d = 2 * np.sqrt(np.asarray(tj.columns["area_left"])[ok] / np.pi)
                z_size = given.left.fx * BALL_IN / d
                rel = f"{np.median(np.abs(tj.xyz[ok, 2] - z_size) / z_size):.1%}"
            lines.append(f"| {seq} | {len(tj)} | {vis} | {int(ok.sum())} | {rel} |")
        lines += ["", "Target (issue 12): the ball tracked on every frame where it is in both views, depths "
                  "agreeing within 5 % (median).", ""]
    atomic_write_text(ROOT / "bench" / "results" / "byu_baseball.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    sys.exit(main())
