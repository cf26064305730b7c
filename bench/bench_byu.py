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


#: Frames (0-based pair index) where the whole ball is inside both images, labelled by looking at
#: the frames (SOURCE.txt gives 11-38 for practice_pitch by file number, i.e. pairs 6-33, and 21-28
#: for Ball8; the ball is also in both views, small and faint, from pair 0 of practice_pitch, and in
#: pair 29 of Ball8, in front of the person's shirt in the left view). practice_pitch pairs 34-35:
#: the ball is cut by the left image's border.
IN_BOTH = {"practice_pitch": set(range(0, 34)), "ball": set(range(21, 30))}
SEQUENCES = (("practice_pitch", "1{}*.jpg", 60.0), ("ball", "Ball8{}*.bmp", 30.0))


def parabola_residual(t: np.ndarray, xyz: np.ndarray) -> float:
    """RMS (rig units) of the residual of a quadratic in time fitted to each axis (ballistics)."""
    res = [xyz[:, i] - np.polyval(np.polyfit(t, xyz[:, i], 2), t) for i in range(3)]
    return float(np.sqrt(np.mean(np.square(res))))


def ball_section(rig_path: Path, rig: object, tmp: Path) -> list[str]:
    """The ball-tracking tables (``trajsig track --target ball`` on both pitches)."""
    from trajsig.capture.size_depth import size_depth, size_depth_summary

    lines = ["## Ball tracking (`trajsig track --target ball`) with the repository's calibration", "",
             "Command: `trajsig track --target ball --ball-diameter 2.9 --left SEQ/…L… --right SEQ/…R… "
             "--rig given.yaml --fps FPS -o traj.csv` (Ball8 at 30 fps, see SOURCE.txt).", "",
             "| sequence | pairs | ball wholly in both views | tracked | of those in both views | "
             "tracked elsewhere | median abs(Z_tri - Z_size) / Z_size | 90th pct | left / right median | "
             "median signed | diameter that would agree (in) | parabola residual RMS (in) | "
             "track CPU / wall (s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    along: list[str] = []
    for name, pat, fps in SEQUENCES:
        folder = DATA / name
        out = tmp / f"{name}.csv"
        c0, w0 = time.process_time(), time.perf_counter()
        rc, msg = _run(["track", "--target", "ball", "--ball-diameter", str(BALL_IN), "--left",
                        str(folder / pat.format("L")), "--right", str(folder / pat.format("R")), "--rig",
                        str(rig_path), "-o", str(out), "--fps", str(fps), "--no-progress"])
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        vis = IN_BOTH[name]
        if rc:
            lines.append(f"| {name} | - | {len(vis)} | failed: {msg.splitlines()[-1]} |" + " - |" * 9)
            continue
        tj = load_trajectory(out)
        ok = np.all(np.isfinite(tj.xyz), axis=1)
        tracked = set(np.flatnonzero(ok).tolist())
        sd = size_depth(tj, rig, BALL_IN)  # type: ignore[arg-type]
        s = size_depth_summary(sd)
        smooth = parabola_residual(tj.t[ok], tj.xyz[ok]) if ok.sum() >= 4 else float("nan")
        lines.append(
            f"| {name} | {len(tj)} | {len(vis)} | {len(tracked)} | {len(tracked & vis)} | "
            f"{len(tracked - vis)} | {s['median_abs_rel']:.1%} | {s['p90_abs_rel']:.1%} | "
            f"{s['median_abs_rel_left']:.1%} / {s['median_abs_rel_right']:.1%} | {s['median_rel']:+.1%} | "
            f"{s['median_implied_diameter']:.2f} | {smooth:.2f} | {cpu:.1f} / {wall:.1f} |")
        missed = sorted(vis - tracked)
        along += [f"### {name}: along the track (in; missed pairs in both views: {missed or 'none'})", "",
                  "| pair | Z_tri left | Z_size left | Z_tri right | Z_size right | d left / right (px) | "
                  "epipolar (px) |", "| --- | --- | --- | --- | --- | --- | --- |"]
        dl, dr = tj.columns["diameter_left"], tj.columns["diameter_right"]
        epi = tj.columns["epipolar_err_px"]
        for k in np.flatnonzero(ok):
            along.append(f"| {k} | {sd.z_left[k]:.1f} | {sd.z_size_left[k]:.1f} | {sd.z_right[k]:.1f} | "
                         f"{sd.z_size_right[k]:.1f} | {dl[k]:.1f} / {dr[k]:.1f} | {epi[k]:.2f} |")
        along.append("")
    lines += ["", "Target (issue 12): the ball tracked on every frame where it is in both views, depths "
              "agreeing within 5 % (median). Z_size = f D / d per camera (D = 2.9 in, d = the minor axis "
              "of the ellipse, or the diameter of the circle, fitted to the ball's outline at half its rim "
              "contrast on the strong side, undistorted px; docs/capture.md); "
              "Z_tri = depth of the triangulated point in that camera's frame. The parabola residual is "
              "the RMS over x, y, z of a quadratic in time fitted per axis (a thrown ball follows "
              "ballistics; the ball is about 2.9 in across).", ""]
    return lines + along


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
        lines += ball_section(t / "given.yaml", given, t)
    atomic_write_text(ROOT / "bench" / "results" / "byu_baseball.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    sys.exit(main())
