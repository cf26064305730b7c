"""``trajsig describe traj.csv -o sig.csv|sig.npz [--estimator polyfit|joint] [--smooth ...]``.

A trajectory that splits at long gaps into several segments gives one file per segment,
``sig.seg0.npz``, ``sig.seg1.npz``, ... (``--segments longest`` writes only the longest to the
given path).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from trajsig.cli_common import CommandError, add_force, check_outputs, positive_or_inf
from trajsig.commands.smooth import add_smoothing_options, smoothing_steps
from trajsig.reproduce.describe import describe_posed
from trajsig.signature.estimation.options import MAX_REL_SE, DescribeOptions, Estimator, GapPolicy, Pose
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory_io import load_trajectory

HELP = "compute the generalized signature [kappa, kappa_s, tau, tau_s] (+ speed) of a trajectory"


def _odd_window(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an odd number of samples, got {text!r}") from None
    if v < 3 or v % 2 == 0:
        raise argparse.ArgumentTypeError(f"window must be an odd number of samples >= 3, got {v}")
    return v


UNITS_MAX_CHARS = 32
"""Longest accepted ``--units`` name."""


def _units(text: str) -> str:
    name = text.strip()
    if not name or len(name) > UNITS_MAX_CHARS or not name.isprintable():
        raise argparse.ArgumentTypeError(
            f"expected a unit name of 1 to {UNITS_MAX_CHARS} printable characters, got {text!r}")
    return name


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "describe", help=HELP,
        description=HELP + ". Output format by extension: .csv (t,kappa,kappa_s,tau,tau_s,speed and "
        "flag columns) or .npz (plus estimator, parameters, start point, initial frame and lost "
        "end samples, so that 'trajsig reproduce' gives back the original).",
    )
    p.add_argument("input", metavar="traj.csv", help="trajectory (.csv with t,x,y,z or .npz)")
    p.add_argument("-o", "--output", required=True, metavar="sig.csv|sig.npz", help="output signature")
    p.add_argument("--estimator", choices=[m.value for m in Estimator],
                   default=Estimator.POLYFIT.value,
                   help="polyfit: local polynomial fits against time (default); joint: joint-invariant "
                   "stencils (loses 3 samples at each end; for clean data)")
    p.add_argument("--window", type=_odd_window, default=None,
                   help="polyfit window in samples (odd; default: chosen from the noise level)")
    p.add_argument("--degree", type=int, default=None, help="polyfit degree (>= 4; default: chosen)")
    p.add_argument("--noise", type=float, default=None, metavar="SIGMA",
                   help="position noise standard deviation in length units (default: estimated)")
    p.add_argument("--max-rel-se", type=positive_or_inf, default=MAX_REL_SE, metavar="R",
                   help="polyfit: report tau (and tau_s) only where its standard error is at most "
                   "R x sqrt(kappa^2 + tau^2) "
                   "(default inf: every defined tau is kept; a finite R leaves uncertain tau NaN)")
    p.add_argument("--pose", choices=[m.value for m in Pose], default=Pose.FITTED.value,
                   help="start pose stored in the NPZ: fitted = the rigid pose whose reproduction best "
                   "retraces the described positions, so 'trajsig reproduce' gives back the original "
                   "(default); frenet = the estimator's Frenet frame at the first sample (exact on clean "
                   "data, noisy under noise)")
    p.add_argument("--units", type=_units, default="m", metavar="NAME",
                   help="length unit of the trajectory, stored in the NPZ (default m; a trajectory "
                   "tracked with a rig is in the rig's board-square units, e.g. 'rig units' or 'in'; "
                   "a CSV signature has no place for it)")
    p.add_argument("--sign-continuous", action="store_true",
                   help="signed curvature, continuous through inflections")
    p.add_argument("--max-gap", type=int, default=3,
                   help="fill gaps of up to this many lost samples by PCHIP (default 3); longer gaps split")
    p.add_argument("--segments", choices=[GapPolicy.ALL.value, GapPolicy.LONGEST.value],
                   default=GapPolicy.ALL.value,
                   help="with several segments: write all (numbered files, default) or the longest")
    add_smoothing_options(p, flag="--smooth", required=False)
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if out.suffix.lower() not in (".csv", ".npz"):
        raise CommandError(f"output {out} must end in .csv or .npz")
    check_outputs([out], [args.input], args.force)
    traj = load_trajectory(args.input)
    options = DescribeOptions(estimator=args.estimator, smooth=smoothing_steps(args), window=args.window,
                              degree=args.degree, noise=args.noise, sign_continuous=args.sign_continuous,
                              max_gap=args.max_gap, gaps=args.segments, pose=args.pose,
                              max_rel_se=args.max_rel_se)
    sigs = [dataclasses.replace(s, units=args.units) for s in describe_posed(traj, options)]
    if len(sigs) == 1:
        pairs = [(sigs[0], out)]
    else:
        pairs = [(s, out.with_name(f"{out.stem}.seg{k}{out.suffix}")) for k, s in enumerate(sigs)]
        check_outputs([p for _, p in pairs], [args.input], args.force)
    for sig, path in pairs:
        save_signature(sig, path)
        print(f"trajsig describe: {len(sig)} samples ({args.estimator}, source samples "
              f"{sig.params['source_start']}..) -> {path}", file=sys.stderr)
    return 0
