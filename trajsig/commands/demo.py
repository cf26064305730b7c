"""``trajsig demo``: the whole chain on built-in synthetic stereo renders, checked against truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trajsig.cli_common import CommandError, add_force, non_negative_int, recording_errors_as_input_errors

HELP = "render a synthetic stereo rig and signing hand, calibrate, run the pipeline (writes demo.rrd)"


def register(subparsers: argparse._SubParsersAction) -> None:
    from trajsig.demo import DEFAULT_OUT

    p = subparsers.add_parser(
        "demo", help=HELP,
        description="Render a synthetic TM-765-like stereo rig, checkerboard calibration views and a "
        "hand signing a 3-D spiral about 1 m away; calibrate the rig from the views; track, smooth, "
        "describe, reproduce (faithful, scaled, reversed, partial, slow, moved) and compare; check "
        "every stage against the ground truth. Everything goes into DIR (default ./trajsig-demo), "
        "including demo.rrd for the Rerun viewer. Takes about 20 s on an idle 2-core machine "
        "(bench/results/demo.md), longer when the machine is busy.",
    )
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                   help=f"output directory, must be new or empty (default ./{DEFAULT_OUT})")
    p.add_argument("--seed", type=non_negative_int, default=7, help="random seed of the scene (default 7)")
    p.add_argument("--frames", type=int, default=150, metavar="N",
                   help="frames of the signing recording at 25 fps (default 150)")
    p.add_argument("--views", type=int, default=14, metavar="N",
                   help="calibration view pairs, two of them partly outside one camera (default 14)")
    p.add_argument("--shape", choices=("spiral", "loop", "figure8", "s", "w"), default="spiral",
                   help="the signed path (default spiral)")
    p.add_argument("--monochrome", action="store_true",
                   help="grey-level cameras like the paper's TM-765 (default: colour)")
    p.add_argument("--quick", action="store_true",
                   help="a smaller demo (80 frames, 8 views) through the same code path")
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trajsig.demo import DemoConfig, run_demo

    if args.frames < 30:
        raise CommandError(f"--frames must be at least 30, got {args.frames}")
    if args.views < 6:
        raise CommandError(f"--views must be at least 6, got {args.views}")
    if args.quick:
        cfg = DemoConfig.quick(seed=args.seed, shape=args.shape, monochrome=args.monochrome)
    else:
        duration = 8.0 * args.frames / 150
        occ = (int(args.frames * 0.79), 6)
        cfg = DemoConfig(seed=args.seed, n_frames=args.frames, duration=duration, lead_in=-duration / 8,
                         occlusion=occ,
                         board_views=args.views, board_partial=2 if args.views >= 10 else 1, shape=args.shape,
                         monochrome=args.monochrome)

    def say(msg: str) -> None:
        print(f"trajsig demo: {msg}", file=sys.stderr, flush=True)

    with recording_errors_as_input_errors():
        res = run_demo(args.out, cfg, force=args.force, say=say, progress=True)
    print_demo_summary(res, Path(args.out))
    return 0


def print_demo_summary(res, out: Path) -> None:  # type: ignore[no-untyped-def]
    rep = res.pipeline.report
    cal = rep["calibration"]
    gt = rep["ground_truth"]
    tr = rep["tracking"]
    e3 = gt["tracking_3d_err_m"]
    print(f"trajsig demo: done in {res.seconds:.0f} s -> {out}/")
    print(f"  calibration  {cal['views_used']} of {cal['views_total']} views used, stereo RMS "
          f"{cal['rms_stereo_px']:.3f} px, baseline error {cal['baseline_err_pct']:.3f} %")
    print(f"  tracking     {tr['frames_tracked']} of {tr['frames_total']} frames "
          f"({gt['hidden_frames']} hidden by the occluder), 3-D error RMS "
          f"{1000 * (e3['rms'] or float('nan')):.2f} mm vs truth")
    sig = gt["signature"]
    rel = sig["kappa_rel_err_median"]
    rel = float("nan") if rel is None else rel
    print(f"  signature    kappa median relative error {100 * rel:.1f} %, "
          f"ubar vs truth {sig['ubar_vs_truth']:.4f}")
    print("  reproduction (ubar: DTW against the signature asked for; RMS against the smoothed track it "
          "was described from, 'shape' after a rigid/similarity alignment; 'truth': against the true path)")
    truth_rep = gt.get("reproduction", {})
    for name, figs in rep["reproduction"].items():
        bits = []
        if figs.get("ubar") is not None:
            bits.append(f"ubar {figs['ubar']:.4f}")
        if figs.get("rms") is not None:
            bits.append(f"rms {1000 * figs['rms']:.2f} mm")
        if figs.get("aligned_rms") is not None:
            bits.append(f"shape rms {1000 * figs['aligned_rms']:.2f} mm")
        t_rms = truth_rep.get(name, {}).get("rep_3d_err_m", {}).get("rms")
        if t_rms is not None:
            bits.append(f"truth rms {1000 * t_rms:.2f} mm")
        print(f"    {name:<9} " + ", ".join(bits))
    print("Files:")
    rows = [("calibration/left, right", "checkerboard views (PNG); truth.json"),
            ("rig.yaml", "calibrated rig (truth/rig_true.yaml is the true one)"),
            ("left.avi, right.avi", "the stereo recording (MJPG); truth/hand.csv its ground truth"),
            ("traj.csv, smooth.csv", "tracked and smoothed 3-D trajectory"),
            ("sig.npz", "generalized signature [kappa, kappa_s, tau, tau_s] + speed"),
            ("rep.csv, rep_*.csv", "reproductions (faithful, then the variants)"),
            ("report.json", "all figures above and more"),
            ("demo.rrd", "the Rerun recording")]
    for name, what in rows:
        print(f"  {out}/{name:<24} {what}")
    print("Open it in the viewer:")
    print(f"  trajsig view {out}/demo.rrd")
    print("Run the pipeline again on the recording:")
    print(f"  trajsig run --left {out}/left.avi --right {out}/right.avi --rig {out}/rig.yaml "
          f"--out {out}-run")
