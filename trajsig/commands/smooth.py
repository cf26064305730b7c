"""``trajsig smooth traj.csv -o smooth.csv --method moving-average|wavelet [options]``.

``--method`` may be repeated (or comma-separated) to chain smoothers in the given order.
"""

from __future__ import annotations

import argparse
import sys

from trajsig.cli_common import CommandError, add_force, check_outputs
from trajsig.signature.smoothing import MovingAverage, Smoother, SmoothStep, Wavelet, chain
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

HELP = "smooth a trajectory (adaptive moving average and/or wavelet smoother, paper Sec. 6.1)"


def _methods(text: str) -> list[Smoother]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    try:
        return [Smoother(n) for n in names]
    except ValueError:
        bad = next(n for n in names if n not in {m.value for m in Smoother})
        raise argparse.ArgumentTypeError(
            f"unknown method {bad!r} (choose from {', '.join(Smoother)})") from None


def _levels(text: str) -> list[int]:
    try:
        vals = []
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                vals.extend(range(a, b + 1))
            elif part:
                vals.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected levels like 2-5 or 1,2,3, got {text!r}") from None
    if not vals or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"wavelet levels must be integers >= 1, got {text!r}")
    return vals


def add_smoothing_options(p: argparse.ArgumentParser, flag: str = "--method",
                          required: bool = True) -> None:
    """Smoother selection and options (shared with ``trajsig describe --smooth``)."""
    p.add_argument(flag, dest="methods", type=_methods, action="append", required=required,
                   metavar="moving-average|wavelet",
                   help="smoother; repeat or comma-separate to chain them in order")
    g = p.add_argument_group("moving-average options")
    g.add_argument("--span", type=int, default=7, help="window length in samples, odd (default 7)")
    g.add_argument("--max-turn", type=float, default=45.0, metavar="DEG",
                   help="the window shrinks where the path turns more than this (default 45 degrees)")
    g.add_argument("--no-adaptive", action="store_true", help="plain centred moving average")
    g = p.add_argument_group("wavelet options")
    g.add_argument("--wavelet", default="db4", help="PyWavelets wavelet name (default db4)")
    g.add_argument("--levels", type=_levels, default=[2, 3, 4, 5],
                   help="detail levels to threshold, 1 = finest (default 2-5)")
    g.add_argument("--threshold-mode", choices=("soft", "hard"), default="soft")
    g.add_argument("--threshold", type=float, default=None,
                   help="fixed threshold in length units (default: universal threshold)")
    g.add_argument("--keep-finest", action="store_true",
                   help="keep detail levels finer than the thresholded ones (default: remove them)")


def _moving_average(args: argparse.Namespace) -> MovingAverage:
    import math

    return MovingAverage(span=args.span, adaptive=not args.no_adaptive, max_turn=math.radians(args.max_turn))


def _wavelet(args: argparse.Namespace) -> Wavelet:
    return Wavelet(wavelet=args.wavelet, levels=tuple(args.levels), mode=args.threshold_mode,
                   threshold=args.threshold, finest="keep" if args.keep_finest else "zero")


STEP_FROM_ARGS = {Smoother.MOVING_AVERAGE: _moving_average, Smoother.WAVELET: _wavelet}
"""Registry: smoother → its step from the parsed options."""


def smoothing_steps(args: argparse.Namespace) -> tuple[SmoothStep, ...]:
    """The smoothing chain (in the order given) from parsed arguments."""
    return tuple(STEP_FROM_ARGS[name](args) for group in args.methods or [] for name in group)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("smooth", help=HELP, description=HELP + ". Lost (NaN) samples stay lost; "
                              "each run of valid samples is smoothed on its own.")
    p.add_argument("input", metavar="traj.csv", help="trajectory (.csv with t,x,y,z or .npz)")
    p.add_argument("-o", "--output", required=True, metavar="smooth.csv", help="output trajectory")
    add_smoothing_options(p)
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs([args.output], [args.input], args.force)
    traj = load_trajectory(args.input)
    if traj.n_valid == 0:
        raise CommandError(f"{args.input}: no valid samples (all positions are empty or NaN)")
    if any(isinstance(s, MovingAverage) for s in smoothing_steps(args)) and args.span > len(traj):
        raise CommandError(f"--span {args.span} exceeds the trajectory's {len(traj)} samples")
    out = chain(traj, smoothing_steps(args))
    save_trajectory(out, args.output)
    names = " + ".join(str(s.method) for s in smoothing_steps(args))
    print(f"trajsig smooth: {len(out)} samples smoothed ({names}) -> {args.output}", file=sys.stderr)
    return 0
