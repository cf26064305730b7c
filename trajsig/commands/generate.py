"""``trajsig generate --model model.npz --label LABEL -o sig.npz|traj.csv``: a signature or a
trajectory reproduced from a class model by Gaussian mixture regression (Wu & Li 2010, §3.2),
with the Section-4 reproduction variants and optional sampled variants. The output's pose follows
the model's recognition invariance (``--pose``; ``signature.classes.canonical_pose``)."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from trajsig.cli_common import CommandError, add_force, check_outputs, non_negative_int, positive_float
from trajsig.commands.reproduce import add_variant_arguments, variant_from_args
from trajsig.signature.classes import load_models
from trajsig.signature.classes.canonical_pose import POSES, generation_pose
from trajsig.signature.limits import check_samples
from trajsig.signature.signature_io import save_signature
from trajsig.signature.trajectory_io import save_trajectory

HELP = "generate a signature or trajectory of a motion class by GMR (optionally sampled variants)"


def _correlation(text: str) -> float:
    if text.strip().lower() in ("inf", "infinity"):
        return math.inf
    return positive_float(text)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "generate", help=HELP,
        description=HELP + ". The GMR conditional mean of the signature given normalised time is "
        "mapped back to a signature with the class's mean duration and length. Output by "
        "extension: .npz = signature NPZ, .csv = reproduced trajectory CSV (override with --what). "
        "With --sample N, N variants drawn from the conditional covariance are written next to "
        "the output as STEM_sample1.EXT ... STEM_sampleN.EXT.",
    )
    p.add_argument("--model", required=True, help="class-model file from 'trajsig learn' (.npz)")
    p.add_argument("--label", required=True, help="class to generate")
    p.add_argument("-o", "--output", required=True, help="output: sig.npz / sig.csv / traj.csv / traj.npz")
    p.add_argument("--what", choices=("auto", "signature", "trajectory"), default="auto",
                   help="what to write (default auto: .npz signature, .csv trajectory)")
    p.add_argument("--n-points", type=int, default=None, metavar="N",
                   help="samples of the generated signature (default: the model's)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="T",
                   help="duration in s (default: the class's mean)")
    p.add_argument("--target-length", type=positive_float, default=None, metavar="L",
                   help="arc length (default: the class's mean; length-normalised models only)")
    p.add_argument("--sample", type=non_negative_int, default=0, metavar="N",
                   help="also write N variants sampled from the GMR conditional covariance")
    p.add_argument("--correlation", type=_correlation, default=0.1, metavar="C",
                   help="correlation length of sampled variants in normalised time (default 0.1; inf = "
                   "one constant offset)")
    p.add_argument("--seed", type=non_negative_int, default=None, help="random seed for --sample")
    p.add_argument("--pose", choices=POSES, default="auto",
                   help="where the output starts: recorded = the reference training recording's start "
                   "and frame; canonical = the origin, with the frame turned to a canonical heading about "
                   "the up direction (yaw models) or the identity frame (rotation models, and none); auto "
                   "(default) = canonical for models learnt with --invariance yaw/rotation, else recorded. "
                   "--start/--frame override either")
    add_variant_arguments(p)
    add_force(p)
    p.set_defaults(func=run)


def sample_paths(output: str | Path, n: int) -> list[Path]:
    """STEM_sample1.EXT ... STEM_sampleN.EXT next to ``output``."""
    out = Path(output)
    return [out.with_name(f"{out.stem}_sample{k + 1}{out.suffix}") for k in range(n)]


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    what = args.what
    if what == "auto":
        what = "signature" if out.suffix.lower() == ".npz" else "trajectory"
    if out.suffix.lower() not in (".npz", ".csv"):
        raise CommandError(f"-o {out}: expected a .npz or .csv file")
    if args.n_points is not None and args.n_points < 2:
        raise CommandError(f"--n-points must be at least 2, got {args.n_points}")
    if args.n_points is not None:  # refuse before allocating
        check_samples(args.n_points, f"--n-points {args.n_points}")
    extra = sample_paths(out, args.sample)
    inputs = [args.model] + ([args.speed_profile] if args.speed_profile else [])
    check_outputs([out, *extra], inputs, args.force)
    models = load_models(args.model)
    model = models.model(args.label)
    try:
        start, frame = generation_pose(model.start, model.frame, models.recognition, args.pose)
    except ValueError as e:
        raise CommandError(f"{args.model}: {e}") from None
    model = dataclasses.replace(model, start=start, frame=frame)
    from trajsig.reproduce.gmr import reproduce_class

    try:
        rep = reproduce_class(model, n_points=args.n_points, duration=args.duration,
                              target_length=args.target_length, samples=args.sample,
                              correlation=args.correlation, rng=args.seed,
                              variant=variant_from_args(args))
    except ValueError as e:
        raise CommandError(f"class {args.label!r}: {e}") from None
    if what == "signature":
        save_signature(rep.signature, out)
        for p, s in zip(extra, rep.sample_signatures, strict=True):
            save_signature(s, p)
    else:
        save_trajectory(rep.trajectory, out)
        for p, t in zip(extra, rep.sample_trajectories, strict=True):
            save_trajectory(t, p)
    print(f"generated {what} of class {args.label!r} ({model.n_components} components, "
          f"{len(rep.signature)} samples, length {rep.trajectory.arc_length():.4g}) -> {out}"
          + (f" (+ {len(extra)} samples)" if extra else ""))
    return 0
