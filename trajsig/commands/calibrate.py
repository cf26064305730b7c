"""``trajsig calibrate --left SRC --right SRC --board 9x6 --square 0.025 -o rig.yaml``.

SRC is a folder of images (sorted by name), a glob, or a video file (then every k-th frame pair
in which the board is found in both views is used, ``--every``). Prints a per-view error table.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from trajsig._fileio import atomic_write_many
from trajsig.calibration.board import Board, BoardError
from trajsig.calibration.calibrate import MODELS, CalibrationOptions, calibrate_images, format_report
from trajsig.calibration.image_io import VideoSpec, expand_source, iter_grey_frames, source_length
from trajsig.calibration.rig_io import camera_info_texts, rig_file_text
from trajsig.cli_common import CommandError, add_force, check_distinct_sources, check_outputs, positive_float
from trajsig.progress import Progress

HELP = "calibrate a stereo pair from checkerboard images or videos (writes the rig YAML/JSON)"


def _board(text: str) -> tuple[int, int]:
    try:
        b = Board.parse(text)
    except BoardError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return b.cols, b.rows


def _int_ge1(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def register(sub: Any) -> None:
    p = sub.add_parser("calibrate", help=HELP, description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--left", required=True, metavar="SRC", help="left images: folder, glob or video")
    p.add_argument("--right", required=True, metavar="SRC", help="right images: folder, glob or video")
    p.add_argument("--board", required=True, type=_board, metavar="COLSxROWS",
                   help="inner corners of the checkerboard, e.g. 9x6")
    p.add_argument("--square", type=positive_float, default=1.0, metavar="LEN",
                   help="square size in your length unit (metres); 1 = lengths in squares (default)")
    p.add_argument("-o", "--output", required=True, metavar="RIG",
                   help="rig file to write (.yaml/.yml OpenCV FileStorage, or .json)")
    p.add_argument("--model", choices=tuple(MODELS), default="k1k2k3p",
                   help="lens distortion model (default k1k2k3p = k1, k2, p1, p2, k3)")
    p.add_argument("--fix-intrinsics", action="store_true",
                   help="keep the mono intrinsics fixed in the stereo solve (default: refine them)")
    p.add_argument("--every", type=_int_ge1, default=None, metavar="K",
                   help="video: use every K-th frame pair in which the board is found (default 10; "
                        "images: 1)")
    p.add_argument("--outlier-factor", type=positive_float, default=3.0, metavar="F",
                   help="reject a view whose RMS exceeds F x the median (and --outlier-min); default 3")
    p.add_argument("--outlier-min", type=positive_float, default=0.5, metavar="PX",
                   help="never call a view an outlier below this RMS (px, default 0.5)")
    p.add_argument("--max-edge-width", type=positive_float, default=6.0, metavar="PX",
                   help="reject blurred boards whose mean edge width exceeds this (px, default 6) "
                        "and a quarter of the corner spacing")
    p.add_argument("--min-views", type=_int_ge1, default=4, metavar="N",
                   help="fewest usable pairs to accept (default 4)")
    p.add_argument("--camera-info", metavar="PREFIX",
                   help="also write ROS camera_info YAML files PREFIX_left.yaml and PREFIX_right.yaml")
    p.add_argument("--report", metavar="JSON", help="also write the per-view report as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    add_force(p)
    p.set_defaults(func=run)


def _inputs(src: list[Path] | VideoSpec) -> list[Path]:
    return [src.path] if isinstance(src, VideoSpec) else list(src)


def _report_json(result: Any) -> str:
    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    rig = result.rig
    out = {
        "rms_stereo_px": num(result.rms_stereo), "rms_left_px": num(result.mono_left.rms),
        "rms_right_px": num(result.mono_right.rms), "epipolar_mean_px": num(result.epipolar_mean_px),
        "baseline": rig.baseline, "T": rig.T.tolist(), "n_used": result.n_used, "n_views": len(result.views),
        "std_intrinsics_left_px": result.mono_left.std_intrinsics.tolist(),
        "std_intrinsics_right_px": result.mono_right.std_intrinsics.tolist(),
        "views": [{"index": v.index, "left": v.left, "right": v.right, "used": v.used, "reason": v.reason,
                   "rms_left_px": num(v.rms_left), "rms_right_px": num(v.rms_right),
                   "rms_stereo_px": num(v.rms_stereo), "edge_width_left_px": num(v.sharpness_left),
                   "edge_width_right_px": num(v.sharpness_right)} for v in result.views],
    }
    return json.dumps(out, indent=2) + "\n"


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix.lower() not in (".yaml", ".yml", ".json"):
        raise CommandError(f"output {out} must end in .yaml, .yml or .json")
    left = expand_source(args.left)
    right = expand_source(args.right)
    if isinstance(left, list) and isinstance(right, list) and len(left) != len(right):
        raise CommandError(f"{len(left)} left images ({args.left}) but {len(right)} right images "
                           f"({args.right})")
    if isinstance(left, VideoSpec) != isinstance(right, VideoSpec):
        raise CommandError(f"--left {args.left} and --right {args.right} must both be videos or both images")
    check_distinct_sources(args.left, args.right)
    video = isinstance(left, VideoSpec)
    every = args.every or (10 if video else 1)
    outputs: list[Path] = [out]
    if args.camera_info:
        outputs += [Path(f"{args.camera_info}_left.yaml"), Path(f"{args.camera_info}_right.yaml")]
    if args.report:
        outputs.append(Path(args.report))
    check_outputs(outputs, _inputs(left) + _inputs(right), force=args.force)

    board = Board(args.board[0], args.board[1], args.square)
    opts = CalibrationOptions(model=args.model, stereo_intrinsics="fix" if args.fix_intrinsics else "refine",
                              outlier_factor=args.outlier_factor, outlier_min_px=args.outlier_min,
                              max_sharpness_px=args.max_edge_width, min_views=args.min_views,
                              fast_check=video, use_sb=not video)  # video: many frames, keep it quick
    total = source_length(left, 1)
    with Progress(total, "detecting the board", "pairs", enabled=not args.quiet) as bar:
        result = calibrate_images(iter_grey_frames(left, 1), iter_grey_frames(right, 1), board, opts,
                                  every=every if video else 1, progress=bar.update)
    # Every output in one step: a failing one (e.g. --camera-info /proc/x) leaves none behind.
    files = [(out, rig_file_text(result.rig, out))]
    if args.camera_info:
        files += list(zip(outputs[1:3], camera_info_texts(result.rig), strict=True))
    if args.report:
        files.append((Path(args.report), _report_json(result)))
    atomic_write_many([(p, text.encode("utf-8")) for p, text in files])
    if not args.quiet:
        print(format_report(result))
        print(f"wrote {out}")
    return 0
