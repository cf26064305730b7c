"""``trajsig run``: the whole chain on a stereo recording — track → smooth → describe →
reproduce → compare — with a report and a Rerun recording."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from trajsig.cli_common import (
    CommandError,
    add_force,
    check_distinct_sources,
    check_outputs,
    float_list,
    positive_float,
    positive_or_inf,
    recording_errors_as_input_errors,
    unit_float,
    warnings_as_lines,
)
from trajsig.signature.estimation.options import MAX_REL_SE, DescribeOptions, Estimator, GapPolicy
from trajsig.signature.smoothing import MovingAverage, Smoother, SmoothStep, Wavelet

if TYPE_CHECKING:
    from trajsig.capture.ball import BallConfig
    from trajsig.capture.stereo_tracking import StereoTrackingConfig
    from trajsig.pipeline.config import PipelineResult

HELP = "track, smooth, describe, reproduce and compare a stereo recording (with a Rerun recording)"


def add_processing_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the post-tracking stages and of the recording (shared with ``demo``)."""
    g = parser.add_argument_group("processing")
    g.add_argument("--smooth", dest="smoothing", choices=[*(m.value for m in Smoother), "none"],
                   default="wavelet",
                   help="smoother before describing (default: wavelet, finest level only)")
    g.add_argument("--smooth-span", type=int, default=3, metavar="N",
                   help="moving-average window in samples, odd (default 3)")
    g.add_argument("--wavelet-levels", default="1", metavar="L[,L...]",
                   help="wavelet detail levels to threshold, 1 = finest (default 1)")
    g.add_argument("--estimator", choices=[m.value for m in Estimator],
                   default=Estimator.POLYFIT.value,
                   help="signature estimator (default: polyfit)")
    g.add_argument("--max-rel-se", type=positive_or_inf, default=MAX_REL_SE, metavar="R",
                   help="polyfit: report tau (and tau_s) only where its standard error is at most "
                   "R x sqrt(kappa^2 + tau^2) "
                   "(default inf: every defined tau is kept; a finite R leaves uncertain tau NaN)")
    g.add_argument("--max-gap", type=int, default=3, metavar="N",
                   help="runs of up to N lost samples are bridged (PCHIP, flagged 'filled') when "
                   "describing (default 3)")
    g.add_argument("--gaps", choices=[GapPolicy.LONGEST.value, GapPolicy.FILL.value],
                   default=GapPolicy.LONGEST.value,
                   help="longer gaps: describe the longest segment between them (longest, default) "
                   "or fail (fill)")
    r = parser.add_argument_group("Rerun recording")
    r.add_argument("--no-rerun", dest="rerun", action="store_false", help="do not write a recording")
    r.add_argument("--image-scale", type=positive_float, default=0.5, metavar="S",
                   help="resize factor of the camera images in the recording, (0, 1] (default 0.5)")
    r.add_argument("--jpeg-quality", type=int, default=80, metavar="Q",
                   help="JPEG quality of the images in the recording, 1-100 (default 80)")


def ball_config(args: argparse.Namespace) -> BallConfig | None:
    """The ball tracker's configuration (``--target ball``) from the tracking options, else None
    (without ``--epipolar-tol`` the ball's gate comes from the rig and the ball's size)."""
    if getattr(args, "target", "hand") != "ball":
        return None
    from trajsig.capture.ball import BallConfig

    return BallConfig(epipolar_tol_px=args.epipolar_tol, refine=not args.no_refine)


def add_segmentation_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--segmentation`` (hand tracking: colour-first CamShift, or the experimental
    foreground-first palm tracker), shared with ``trajsig track``."""
    parser.add_argument("--segmentation", choices=("auto", "colour", "foreground"), default="auto",
                        help="hand segmentation: auto (default: both trackers tried on the first 90 "
                             "pairs, the one tracking more of them used; the choice is reported), "
                             "colour (CamShift on the learnt colour histogram) or foreground "
                             "(static-camera background model, palm of the moving hand-with-forearm "
                             "blob; see docs/capture.md)")


def tracking_config(args: argparse.Namespace) -> StereoTrackingConfig:
    """The stereo tracker's configuration from the tracking options (as ``trajsig track``)."""
    from trajsig.capture.stereo_tracking import StereoTrackingConfig
    from trajsig.capture.tracker import TrackerConfig

    bg = {"auto": None, "on": True, "off": False}[args.monochrome_background]
    tracker = TrackerConfig(background=bg) if args.min_confidence is None else \
        TrackerConfig(min_confidence=args.min_confidence, background=bg)
    return StereoTrackingConfig(tracker=tracker, epipolar_tol_px=args.epipolar_tol, refine=not args.no_refine,
                                segmentation=getattr(args, "segmentation", "auto"))


def smoothing_steps(args: argparse.Namespace) -> tuple[SmoothStep, ...]:
    """The smoothing chain of ``--smooth`` / ``--smooth-span`` / ``--wavelet-levels``."""
    if args.smoothing == "moving-average":
        if args.smooth_span < 1 or args.smooth_span % 2 == 0:
            raise CommandError(f"--smooth-span must be an odd number >= 1, got {args.smooth_span}")
        return (MovingAverage(span=args.smooth_span),)
    if args.smoothing == "wavelet":
        try:
            levels = tuple(int(v) for v in args.wavelet_levels.split(",") if v.strip())
        except ValueError:
            raise CommandError(f"--wavelet-levels: expected integers like 1 or 1,2, got "
                               f"{args.wavelet_levels!r}") from None
        if not levels or min(levels) < 1:
            raise CommandError(f"--wavelet-levels must be integers >= 1, got {args.wavelet_levels!r}")
        return (Wavelet(levels=levels),)
    return ()


def describe_options(args: argparse.Namespace) -> DescribeOptions:
    """The pipeline's describe options from the processing arguments (shared with ``demo``)."""
    from trajsig.pipeline.config import DEFAULT_DESCRIBE

    if args.max_gap < 0:
        raise CommandError(f"--max-gap must be non-negative, got {args.max_gap}")
    return DEFAULT_DESCRIBE.replace(smooth=smoothing_steps(args), estimator=args.estimator,
                                    max_gap=args.max_gap, gaps=args.gaps,
                                    max_rel_se=getattr(args, "max_rel_se", MAX_REL_SE))


def register(subparsers: argparse._SubParsersAction) -> None:
    from trajsig.commands.reproduce import add_variant_arguments

    p = subparsers.add_parser(
        "run", help=HELP,
        description="Run the whole chain on two synchronised recordings (video files, image folders "
        "or globs) of a calibrated stereo rig: CamShift tracking and triangulation, smoothing, the "
        "generalized signature, a reproduction (with any Section-4 variant flags) and its DTW "
        "comparison with the original. Writes DIR/traj.csv, smooth.csv, sig.npz, rep.csv, "
        "report.json and run.rrd (open it with `trajsig view DIR/run.rrd`). With variant flags, "
        "the faithful reproduction is added as rep_faithful.csv for comparison.",
    )
    p.add_argument("--left", required=True, metavar="SRC",
                   help="left recording: video, image folder or glob")
    p.add_argument("--right", required=True, metavar="SRC",
                   help="right recording: video, image folder or glob")
    p.add_argument("--rig", required=True, help="calibrated rig (.yaml/.json from `trajsig calibrate`)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (must be new or empty)")
    p.add_argument("--rrd", default=None, metavar="FILE.rrd", help="recording path (default DIR/run.rrd)")
    t = p.add_argument_group("tracking")
    t.add_argument("--sync", choices=("strict", "truncate", "timestamps"), default="strict",
                   help="pairing of streams with different lengths or rates (default: strict = refuse)")
    t.add_argument("--fps", type=positive_float, default=None,
                   help="frame rate of image folders (default 25) or override of the videos' rate")
    t.add_argument("--target", choices=("hand", "ball"), default="hand",
                   help="what to follow: hand (default) or ball (a thrown ball against static cameras; "
                        "see trajsig track --target ball)")
    t.add_argument("--ball-diameter", type=positive_float, default=None, metavar="D",
                   help="--target ball: the ball's true diameter (rig length unit); report.json then has "
                        "tracking.size_depth, the depth from its apparent size against the triangulated one")
    t.add_argument("--roi-left", type=float_list(4, "--roi-left"), default=None, metavar="X,Y,W,H",
                   help="initial hand box in the left view (default: found automatically)")
    t.add_argument("--roi-right", type=float_list(4, "--roi-right"), default=None, metavar="X,Y,W,H",
                   help="initial hand box in the right view")
    t.add_argument("--max-frames", type=int, default=None, metavar="N", help="process at most N frame pairs")
    t.add_argument("--epipolar-tol", type=positive_float, default=None, metavar="PX",
                   help="pairs farther than this from the epipolar constraint are lost (default: from "
                        "the rig's RMS and the palm size in each view, 4 sigma, as in trajsig track)")
    t.add_argument("--min-confidence", type=unit_float, default=None, metavar="C",
                   help="per-view tracking confidence below which a frame is lost (default: the tracker's)")
    add_segmentation_argument(t)
    t.add_argument("--monochrome-background", choices=("auto", "on", "off"), default="auto",
                   help="static-background model for segmentation (auto: on for grey streams)")
    t.add_argument("--no-refine", action="store_true",
                   help="linear triangulation only (no reprojection-error refinement)")
    add_processing_arguments(p)
    add_variant_arguments(p)
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trajsig.calibration.rig_io import load_rig
    from trajsig.commands.reproduce import variant_from_args
    from trajsig.pipeline import PipelineConfig, RunInputs, TrackOptions, run_pipeline
    from trajsig.reproduce.variant import Variant

    if (args.roi_left is None) != (args.roi_right is None):
        raise CommandError("give both --roi-left and --roi-right, or neither")
    if args.target == "ball" and args.roi_left is not None:
        raise CommandError("--roi-left/--roi-right are for --target hand; the ball is found automatically")
    if args.ball_diameter is not None and args.target != "ball":
        raise CommandError("--ball-diameter needs --target ball")
    if not 1 <= args.jpeg_quality <= 100:
        raise CommandError(f"--jpeg-quality must be in 1..100, got {args.jpeg_quality}")
    if args.image_scale > 1:
        raise CommandError(f"--image-scale must be in (0, 1], got {args.image_scale:g}")
    if args.max_frames is not None and args.max_frames < 1:
        raise CommandError(f"--max-frames must be positive, got {args.max_frames}")
    for name in ("left", "right", "rig"):
        if not (Path(getattr(args, name)).exists() or any(c in getattr(args, name) for c in "*?[")):
            raise CommandError(f"--{name} {getattr(args, name)}: no such file or directory")
    check_distinct_sources(args.left, args.right)
    # The recording is an output too: never an input (video, rig, speed profile), never over a
    # non-regular file (pipeline.run_pipeline also refuses an existing one without --force).
    if args.rrd is not None:
        check_outputs([args.rrd], [args.left, args.right, args.rig, getattr(args, "speed_profile", None)],
                      force=args.force)
    rig = load_rig(args.rig)
    try:
        variant = variant_from_args(args)
    except ValueError as e:
        raise CommandError(str(e)) from None
    variants = {variant.name: variant}
    if variant.name != "faithful":
        variants["faithful"] = Variant(integrator=variant.integrator)
    track = TrackOptions(config=tracking_config(args),
                         roi_left=None if args.roi_left is None else tuple(args.roi_left),
                         roi_right=None if args.roi_right is None else tuple(args.roi_right),
                         target=args.target, ball=ball_config(args), ball_diameter=args.ball_diameter)
    config = PipelineConfig(describe=describe_options(args), variants=variants, track=track,
                            rerun=args.rerun, image_scale=args.image_scale,
                            jpeg_quality=args.jpeg_quality, max_frames=args.max_frames)
    files = {"rig": args.rig}
    if getattr(args, "speed_profile", None):
        files["speed_profile"] = args.speed_profile
    inputs = RunInputs(args.left, args.right, rig, sync=args.sync, fps=args.fps, files=files)

    def say(msg: str) -> None:
        print(f"trajsig run: {msg}", file=sys.stderr)

    with warnings_as_lines("run"), recording_errors_as_input_errors():
        res = run_pipeline(inputs, args.out, config, force=args.force, rrd=args.rrd,
                           progress=True, say=say)
    print_summary(res)
    return 0


def print_summary(res: PipelineResult) -> None:
    """A few lines: tracked frames, errors, ū of each variant, where the files are."""
    rep = res.report
    tr = rep["tracking"]
    frac = tr.get("tracked_fraction")
    print(f"tracked {tr['frames_tracked']} of {tr['frames_total']} frames"
          + (f" ({100 * frac:.1f} %)" if frac is not None else ""))
    for col in ("reproj_err_px", "epipolar_err_px"):
        st = tr.get(col) or {}
        if st.get("median") is not None:
            print(f"  {col}: median {st['median']:.3f} px, max {st['max']:.3f} px")
    unit = rep["signature"].get("units", "")

    def length(v: float) -> str:
        return f"{1000 * v:.2f} mm" if unit == "m" else f"{v:.4g} {unit}".rstrip()

    for name, figs in rep["reproduction"].items():
        if figs.get("error"):
            print(f"  reproduction {name}: failed: {figs['error']}")
            continue
        bits = [f"ubar {figs['ubar']:.4g}"] if figs.get("ubar") is not None else []
        if figs.get("rms") is not None:
            bits.append(f"rms {length(figs['rms'])}")
        if figs.get("aligned_rms") is not None:
            bits.append(f"shape rms {length(figs['aligned_rms'])} (after alignment)")
        print(f"  reproduction {name}: " + ", ".join(bits))
    for key, path in res.files.items():
        print(f"  {key:<24} {path}")
    if "recording" in res.files:
        print(f"open the recording: trajsig view {res.files['recording']}")
