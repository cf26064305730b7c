"""``trajsig track --left SRC --right SRC --rig RIG -o traj.csv [--roi-left X,Y,W,H --roi-right X,Y,W,H]``

Hand tracking (palm centre; CamShift, colour + background models) in both views of a calibrated
stereo pair, epipolar check and triangulation into a 3-D trajectory CSV (``t,x,y,z`` + ``frame``,
per-view centres, confidences, ``reproj_err_px``, ``epipolar_err_px``, ``status``; lost frames keep
their row, empty x,y,z). How it works, the status codes and the gating: docs/capture.md.

``--target ball``: a thrown ball instead of the hand (static cameras: background + motion, round
blobs, stereo and 3-D continuity; :mod:`capture.ball`); traj.csv gets ``diameter_left`` and
``diameter_right`` (px), and with ``--ball-diameter D`` the depth from the ball's apparent size is
compared with the triangulated depth.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from trajsig.calibration.rig_io import load_rig
from trajsig.capture.ball import BallConfig, track_ball
from trajsig.capture.debug_video import DebugVideo
from trajsig.capture.size_depth import size_depth, size_depth_summary
from trajsig.capture.sources import SYNC_POLICIES, StereoSource, open_source
from trajsig.capture.stereo_tracking import track_stereo
from trajsig.capture.tracker import TrackerConfig
from trajsig.cli_common import (
    CommandError,
    add_force,
    check_distinct_sources,
    check_outputs,
    float_list,
    positive_float,
    unit_float,
)
from trajsig.commands.run import add_segmentation_argument, tracking_config
from trajsig.progress import Progress
from trajsig.signature.trajectory_io import save_trajectory

HELP = "track the hand in a stereo pair of streams (CamShift) and triangulate a 3-D trajectory"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("track", help=HELP, description=HELP + " (or, with --target ball, a thrown "
                              "ball). SRC is a video file, an image folder (sorted by name) or a glob.")
    p.add_argument("--left", required=True, metavar="SRC", help="left camera stream")
    p.add_argument("--right", required=True, metavar="SRC", help="right camera stream")
    p.add_argument("--rig", required=True, metavar="RIG", help="calibrated rig (.yaml or .json)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="trajectory .csv (or .npz)")
    p.add_argument("--target", choices=("hand", "ball"), default="hand",
                   help="what to follow: hand (palm centre, default) or ball (a small fast round blob "
                        "against the static background of each camera; its apparent diameter in px "
                        "goes into traj.csv)")
    p.add_argument("--ball-diameter", type=positive_float, default=None, metavar="D",
                   help="--target ball: the ball's true diameter in the rig's length unit (a baseball "
                        "is 2.9 in); prints the agreement of the depth from its apparent size with "
                        "the triangulated depth")
    p.add_argument("--roi-left", type=float_list(4, "--roi-left"), metavar="X,Y,W,H",
                   help="initial hand box in the left view (default: found automatically)")
    p.add_argument("--roi-right", type=float_list(4, "--roi-right"), metavar="X,Y,W,H",
                   help="initial hand box in the right view")
    p.add_argument("--sync", choices=SYNC_POLICIES, default="strict",
                   help="pairing of the streams: strict (same length and rate, default), truncate "
                        "(stop at the shorter), timestamps (nearest right frame in time)")
    p.add_argument("--fps", type=positive_float, default=None,
                   help="frame rate of image folders (default 25) or override of the videos' rate")
    p.add_argument("--epipolar-tol", type=positive_float, default=None, metavar="PX",
                   help="pairs farther than this from the epipolar constraint are lost (default: from "
                        "the rig's RMS and the palm size in each view, 4 sigma; see docs/capture.md)")
    p.add_argument("--min-confidence", type=unit_float, default=TrackerConfig().min_confidence,
                   help=f"per-view confidence below which a frame is lost (default "
                        f"{TrackerConfig().min_confidence})")
    add_segmentation_argument(p)
    p.add_argument("--monochrome-background", choices=("auto", "on", "off"), default="auto",
                   help="static-background model for segmentation (auto: on for grey streams)")
    p.add_argument("--no-refine", action="store_true",
                   help="linear triangulation only (no reprojection-error refinement)")
    p.add_argument("--debug-video", metavar="OUT.mp4",
                   help="write both views side by side with windows, centres and epipolar lines")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress (default: a bar on a terminal, else a status line every 10 s)")
    add_force(p)
    p.set_defaults(func=run)


def _warn_to_stderr(bar: Any) -> Any:
    def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        text = f"trajsig track: warning: {message}"
        if bar is not None:
            bar.write(text)
        else:
            print(text, file=sys.stderr)
    return show


def run(args: argparse.Namespace) -> int:
    if args.debug_video is not None and Path(args.debug_video).suffix.lower() not in (".mp4", ".avi"):
        raise CommandError(f"--debug-video {args.debug_video}: the debug video must end in .mp4 or .avi")
    check_distinct_sources(args.left, args.right)
    check_outputs([args.output, args.debug_video], inputs=[args.left, args.right, args.rig], force=args.force)
    if args.target == "ball" and (args.roi_left is not None or args.roi_right is not None):
        raise CommandError("--roi-left/--roi-right are for --target hand; the ball is found automatically")
    if args.ball_diameter is not None and args.target != "ball":
        raise CommandError("--ball-diameter needs --target ball")
    rig = load_rig(args.rig)
    source = StereoSource(open_source(args.left, args.fps), open_source(args.right, args.fps), sync=args.sync)
    cfg = tracking_config(args)
    bar = Progress(source.n_frames, "tracking", "pairs", enabled=not args.no_progress)
    progress = bar.update
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _warn_to_stderr(bar)
        try:
            if args.target == "ball":
                bcfg = BallConfig(epipolar_tol_px=args.epipolar_tol, refine=not args.no_refine)

                def tracker(on_frame: Any = None, dv: DebugVideo | None = None) -> Any:
                    return track_ball(source, rig, bcfg, progress=progress, on_frame=on_frame)
            else:
                def tracker(on_frame: Any = None, dv: DebugVideo | None = None) -> Any:
                    def on_choice(reason: str) -> None:
                        bar.write(f"segmentation {reason}")
                        if dv is not None:
                            dv.note = reason.split(" (")[0]
                    return track_stereo(source, rig, cfg, args.roi_left, args.roi_right, progress=progress,
                                        on_frame=on_frame, on_choice=on_choice)
            if args.debug_video is not None:
                with DebugVideo(args.debug_video, rig, fps=source.fps) as dv:
                    res = tracker(dv.add, dv)
            else:
                res = tracker()
        finally:
            bar.close()
    save_trajectory(res.trajectory, args.output)
    tj = res.trajectory
    print(f"tracked {tj.n_valid} of {len(tj)} frames ({args.target} found at frame {res.init_frame}; "
          f"{res.n_unreadable} unreadable) -> {args.output}", file=sys.stderr)
    if args.ball_diameter is not None and tj.n_valid:
        s = size_depth_summary(size_depth(tj, rig, args.ball_diameter))
        print(f"depth from the ball's size ({args.ball_diameter:g} across) vs triangulated: median "
              f"|dZ|/Z {s['median_abs_rel']:.1%}, 90th pct {s['p90_abs_rel']:.1%} over {s['n']} frames "
              f"(median signed {s['median_rel']:+.1%}; the size that would agree: "
              f"{s['median_implied_diameter']:.3g})", file=sys.stderr)
    return 0
