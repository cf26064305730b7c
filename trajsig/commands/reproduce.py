"""``trajsig reproduce``: a trajectory from a signature, with the paper's Section-4 variants.

Also provides :func:`add_variant_arguments` and :func:`variant_from_args`, shared by the commands
that reproduce trajectories (``run``, ``generate``).
"""

from __future__ import annotations

import argparse
import re

from trajsig.cli_common import (
    CommandError,
    add_force,
    check_outputs,
    float_list,
    non_negative_int,
    positive_float,
)
from trajsig.reproduce.integrators import Integrator
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.speed import SpeedSource
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import ResampleMethod, load_gain_profile
from trajsig.signature.limits import check_samples
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory_io import save_trajectory


def add_variant_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the reproduction options (pose, scale, speed control, resampling, skip, reverse,
    integrator, speed source, length) to ``parser``; read them back with :func:`variant_from_args`.

    Also lets ``parser`` take comma lists that start with a minus sign as values
    (``--start -50,30,-160``), which argparse would otherwise read as an unknown option.
    """
    # argparse treats "-50,30,-160" as an option string because its negative-number pattern
    # does not allow commas; widen it for this parser (it has no options that look like numbers).
    parser._negative_number_matcher = re.compile(r"^-\.?\d")
    g = parser.add_argument_group("reproduction (Wu & Li 2010, Sections 3-4)")
    g.add_argument("--start", type=float_list(3, "--start"), metavar="X,Y,Z",
                   help="first point (default: the described trajectory's own start, else the origin)")
    g.add_argument("--frame", type=float_list(6, "--frame"), metavar="Tx,Ty,Tz,Nx,Ny,Nz",
                   help="initial Frenet frame T and N (B = T x N; must be orthonormal); default: the "
                   "described trajectory's own frame, else the identity")
    g.add_argument("--scale", type=float, default=1.0, metavar="D",
                   help="scale factor delta > 0 about the start point (Section 4.2; default 1)")
    sp = g.add_mutually_exclusive_group()
    sp.add_argument("--speed-gain", type=float, default=None, metavar="D",
                    help="constant speed control Delta(t) = D in the position update (Eq. 13). The "
                    "frames are unchanged, so the path is the same shape D times as long about its "
                    "start (the same as --scale D) at the same times: D times the speed. For the same "
                    "path at another speed use --resample-step")
    sp.add_argument("--speed-profile", default=None, metavar="GAIN.CSV",
                    help="speed control Delta(t) from a CSV with columns t,gain covering the "
                    "signature's times")
    g.add_argument("--resample-step", type=float, default=None, metavar="S",
                   help="arc-length-preserving speed control: re-interpolate with a step of S samples "
                   "(0.5 halves the speed, 2 doubles it)")
    g.add_argument("--resample-method", choices=[m.value for m in ResampleMethod],
                   default=ResampleMethod.LINEAR.value,
                   help="linear: the paper's linear interpolation (default); hermite: C2 quintic Hermite "
                   "along the reproduced curve (keeps it smooth)")
    g.add_argument("--skip-first", type=non_negative_int, default=0, metavar="K",
                   help="do not reproduce the first K samples (Section 4.3)")
    g.add_argument("--skip-last", type=non_negative_int, default=0, metavar="K",
                   help="do not reproduce the last K samples (Section 4.3)")
    g.add_argument("--reverse", action="store_true",
                   help="reproduce the reversed traversal (default start: the far end)")
    g.add_argument("--integrator", choices=[m.value for m in Integrator],
                   default=Integrator.DARBOUX.value,
                   help="darboux: exact piecewise helix, 2nd order (default); magnus4: 4th order; "
                   "euler: the paper's Eqs. 7-12")
    g.add_argument("--speed-from", choices=[m.value for m in SpeedSource],
                   default=SpeedSource.AUTO.value,
                   help="speed source: auto (speed channel, else recovered from kappa/tau), channel, "
                   "recover, or paper (Eq. 8 as printed)")
    g.add_argument("--length", type=positive_float, default=None, metavar="L",
                   help="total arc length, for a signature without speed information (e.g. a helix)")


def variant_from_args(args: argparse.Namespace) -> Variant:
    """The :class:`Variant` of parsed reproduction options (the CLI edge: converted once here).

    Reads the ``--speed-profile`` CSV (raises ``InputError`` naming the file on bad content);
    invalid settings (a non-orthonormal frame, a non-positive scale) raise ``InputError``.
    """
    profile = None
    if getattr(args, "speed_profile", None):
        profile = load_gain_profile(args.speed_profile)
    return Variant(start=args.start, frame=args.frame, scale=args.scale, speed_gain=args.speed_gain,
                   speed_profile=profile, resample_step=args.resample_step,
                   resample_method=getattr(args, "resample_method", ResampleMethod.LINEAR),
                   skip_first=args.skip_first, skip_last=args.skip_last, reverse=bool(args.reverse),
                   integrator=args.integrator, speed_from=args.speed_from, length=args.length)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "reproduce", help="reproduce a trajectory from a signature (with invariant variants)",
        description="Reproduce a 3-D trajectory from a signature CSV/NPZ (Wu & Li 2010, Section 3.1) "
        "with the Section-4 variants. Without --start/--frame an NPZ signature starts from the "
        "described trajectory's own pose, so describe -> reproduce gives back the original. The "
        "output has the signature's t values (resampling aside) and columns s (arc length) and "
        "frame_orth_err.",
    )
    p.add_argument("signature", help="signature file (.csv or .npz)")
    p.add_argument("-o", "--output", required=True, help="output trajectory (.csv or .npz)")
    add_variant_arguments(p)
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    inputs = [args.signature] + ([args.speed_profile] if args.speed_profile else [])
    check_outputs([args.output], inputs, args.force)
    sig = load_signature(args.signature)
    if args.resample_step is not None and args.resample_step > 0:  # refuse before allocating
        check_samples(len(sig) / args.resample_step, f"--resample-step {args.resample_step:g}")
    try:
        variant = variant_from_args(args)
        traj = reproduce(sig, variant)
    except ValueError as e:
        raise CommandError(f"{args.signature}: {e}") from None
    save_trajectory(traj, args.output)
    length = traj.arc_length()  # of what was produced (scale and speed gain included)
    factor = float(variant.scale) * float(variant.speed_gain or 1.0)
    note = f" ({factor:g} x the signature's)" if factor != 1.0 else ""
    print(f"reproduced {len(traj)} samples ({variant.integrator}), path length "
          f"{length:.6g} {sig.units}{note} -> {args.output}")
    return 0
