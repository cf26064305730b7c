"""``trajsig track --left SRC --right SRC --rig RIG -o traj.csv [--roi-left X,Y,W,H --roi-right X,Y,W,H]``

Hand tracking (palm centre; CamShift, colour + background models) in both views of a calibrated
stereo pair, epipolar check and triangulation into a 3-D trajectory CSV (``t,x,y,z`` + ``frame``,
per-view centres, confidences, ``reproj_err_px``, ``epipolar_err_px``, ``status``; lost frames keep
their row, empty x,y,z). How it works, the status codes and the gating: docs/capture.md.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from trajsig.calibration.rig_io import load_rig
from trajsig.capture.debug_video import DebugVideo
from trajsig.capture.sources import SYNC_POLICIES, StereoSource, open_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo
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
from trajsig.progress import Progress
from trajsig.signature.trajectory_io import save_trajectory

HELP = "track the hand in a stereo pair of streams (CamShift) and triangulate a 3-D trajectory"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("track", help=HELP, description=HELP + ". SRC is a video file, an image "
                              "folder (sorted by name) or a glob.")
    p.add_argument("--left", required=True, metavar="SRC", help="left camera stream")
    p.add_argument("--right", required=True, metavar="SRC", help="right camera stream")
    p.add_argument("--rig", required=True, metavar="RIG", help="calibrated rig (.yaml or .json)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="trajectory .csv (or .npz)")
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
                        "the rig's RMS and the palm size, 3 sigma + 0.2 r; see docs/capture.md)")
    p.add_argument("--min-confidence", type=unit_float, default=TrackerConfig().min_confidence,
                   help=f"per-view confidence below which a frame is lost (default "
                        f"{TrackerConfig().min_confidence})")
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
    rig = load_rig(args.rig)
    source = StereoSource(open_source(args.left, args.fps), open_source(args.right, args.fps), sync=args.sync)
    bg = {"auto": None, "on": True, "off": False}[args.monochrome_background]
    cfg = StereoTrackingConfig(tracker=TrackerConfig(min_confidence=args.min_confidence, background=bg),
                               epipolar_tol_px=args.epipolar_tol, refine=not args.no_refine)
    bar = Progress(source.n_frames, "tracking", "pairs", enabled=not args.no_progress)
    progress = bar.update
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _warn_to_stderr(bar)
        try:
            if args.debug_video is not None:
                with DebugVideo(args.debug_video, rig, fps=source.fps) as dv:
                    res = track_stereo(source, rig, cfg, args.roi_left, args.roi_right, progress=progress,
                                       on_frame=dv.add)
            else:
                res = track_stereo(source, rig, cfg, args.roi_left, args.roi_right, progress=progress)
        finally:
            bar.close()
    save_trajectory(res.trajectory, args.output)
    tj = res.trajectory
    print(f"tracked {tj.n_valid} of {len(tj)} frames (hand found at frame {res.init_frame}; "
          f"{res.n_unreadable} unreadable) -> {args.output}", file=sys.stderr)
    return 0
