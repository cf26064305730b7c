#!/usr/bin/env python3
"""Regenerate the synthetic stereo hand scenes listed in ``manifest.csv`` (deterministically).

Each scene is written to ``OUT/<name>/`` as::

    left/000000.png ...   right/000000.png ...   (or left.avi / right.avi with --format avi: MJPG;
                          left.mp4 / right.mp4 with --format mp4: MPEG-4 Part 2, ``mp4v``)
    rig.yaml              the true rig the scene was rendered through (OpenCV FileStorage)
    truth.csv             frame,t,x,y,z,u_left,v_left,u_right,v_right,hidden
    visible.csv           (forearm scenes) frame,visible_left,visible_right: the palm in the image
                          and not hidden, per view (the hand may enter one view late)
    scene.json            the scene parameters

Rows of kind ``hand`` (the default) are :class:`capture.hand_scene.HandScene` s (a small hand on a
parallel rig); rows of kind ``arm`` are :class:`capture.arm_scene.ArmScene` s: a palm with its forearm
running to the image border and opening fingers, on a toed-in rig ``rig_angle_deg`` apart (720x720,
f ~ 650 px, both cameras 1 m from the work point), optionally in a skin-toned room, with
white-balance and exposure drift, the hand entering the right view after ``late_entry_s``; their
truth is the 3-D palm centre. H.264 cannot be written with OpenCV's bundled FFmpeg here (see
docs/capture.md), so the videos are MJPG or mp4v.

Usage: ``python datasets/make_scenes.py [--out datasets/generated] [--format png|avi|mp4] [NAME ...]``.
Then e.g. ``trajsig track --left OUT/colour_figure8/left --right OUT/colour_figure8/right
--rig OUT/colour_figure8/rig.yaml -o traj.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import cv2
from trajsig.calibration.rig_io import save_rig
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.hand_scene import HandScene, SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.signature.atomic import atomic_write_text

HERE = Path(__file__).resolve().parent


def read_manifest(path: Path = HERE / "manifest.csv") -> list[dict[str, str]]:
    """Rows of the scene manifest."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def scene_from_row(row: dict[str, str]) -> HandScene:
    """The :class:`HandScene` (or, for kind ``arm``, :class:`ArmScene`) a manifest row describes."""
    occ = None
    if row["occlusion_start"]:
        occ = (int(row["occlusion_start"]), int(row["occlusion_frames"]))
    common = {"n_frames": int(row["n_frames"]), "monochrome": row["monochrome"] == "1", "occlusion": occ,
              "motion_blur": int(row["motion_blur"]), "flicker": float(row["flicker"]),
              "noise_sigma": float(row["noise_sigma"]), "n_distractors": int(row["n_distractors"]),
              "seed": int(row["scene_seed"])}
    if row.get("kind", "hand") == "arm":
        angle = float(row["rig_angle_deg"])
        rig = make_converging_rig(angle, seed=int(row["rig_seed"]))
        n = int(row["n_frames"])
        path = HandPath(shape=row["shape"], extent=float(row["extent_m"]),
                        center=(0.0, 0.0, float(row["center_z_m"])), duration=n / 30.0)
        cfg = SceneConfig(path=path, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                          light_dir=(-0.3, -0.5, -0.8), supersample=2, **common)
        return ArmScene(rig, cfg, ArmConfig(rig_angle_deg=angle, late_entry=float(row["late_entry_s"] or 0),
                                            skin_room=row["skin_room"] == "1"))
    rig = make_tm765_rig(seed=int(row["rig_seed"]), baseline=float(row["baseline_m"]))
    path = HandPath(shape=row["shape"], extent=float(row["extent_m"]),
                    center=(0.5 * float(row["baseline_m"]), 0.0, float(row["center_z_m"])))
    return HandScene(rig, SceneConfig(path=path, **common))


def write_scene(scene: HandScene, out: Path, fmt: str = "png") -> None:
    """Write frames, rig, truth and parameters of ``scene`` into the folder ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    save_rig(scene.rig, out / "rig.yaml")
    atomic_write_text(out / "truth.csv", scene.truth.csv_text())
    cfg = scene.config
    params = {k: getattr(cfg, k) for k in cfg.__dataclass_fields__ if k != "path"}
    params["path"] = {k: getattr(cfg.path, k) for k in cfg.path.__dataclass_fields__}
    if isinstance(scene, ArmScene):
        params["arm"] = {k: getattr(scene.arm, k) for k in scene.arm.__dataclass_fields__}
        vis = scene.visible
        atomic_write_text(out / "visible.csv", "frame,visible_left,visible_right\n" + "".join(
            f"{k},{int(a)},{int(b)}\n" for k, (a, b) in enumerate(vis)))
    atomic_write_text(out / "scene.json", json.dumps(params, indent=2, default=list) + "\n")
    w, h = scene.cameras[0].image_size
    if fmt in ("avi", "mp4"):
        fourcc = "MJPG" if fmt == "avi" else "mp4v"
        writers = [cv2.VideoWriter(str(out / f"{v}.{fmt}"), cv2.VideoWriter_fourcc(*fourcc), cfg.fps, (w, h),
                                   not cfg.monochrome) for v in ("left", "right")]
        if not all(wr.isOpened() for wr in writers):
            raise OSError(f"{out}: cannot write {fourcc} videos")
        try:
            for _k, _t, left, right in scene.frames():
                writers[0].write(left)
                writers[1].write(right)
        finally:
            for wr in writers:
                wr.release()
        return
    for v in ("left", "right"):
        (out / v).mkdir(exist_ok=True)
    for k, _t, left, right in scene.frames():
        cv2.imwrite(str(out / "left" / f"{k:06d}.png"), left)
        cv2.imwrite(str(out / "right" / f"{k:06d}.png"), right)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help="scenes to make (default: all in the manifest)")
    ap.add_argument("--out", type=Path, default=HERE / "generated", help="output folder")
    ap.add_argument("--format", choices=("png", "avi", "mp4"), default="png")
    args = ap.parse_args(argv)
    rows = read_manifest()
    known = {r["name"] for r in rows}
    for n in args.names:
        if n not in known:
            print(f"make_scenes: error: unknown scene {n!r} (see manifest.csv)", file=sys.stderr)
            return 1
    for row in rows:
        if args.names and row["name"] not in args.names:
            continue
        write_scene(scene_from_row(row), args.out / row["name"], args.format)
        print(f"{row['name']}: {args.out / row['name']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
