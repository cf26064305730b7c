"""``trajsig import auslan|msr SRC --out DIR``: real recordings → trajectory CSVs + ``manifest.csv``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from trajsig._fileio import staged_dir
from trajsig.cli_common import CommandError, add_force
from trajsig.importers import AUSLAN_RATE_HZ, MSR_RATE_HZ, MSR_RIGHT_HAND, import_dataset, planned_outputs
from trajsig.progress import track

HELP = "import Auslan PowerGlove or MSR Action3D recordings as trajectory CSVs plus a manifest"


def _odd(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an odd positive integer, got {text!r}") from None
    if v < 1 or v % 2 == 0:
        raise argparse.ArgumentTypeError(f"expected an odd positive integer, got {text!r}")
    return v


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "import", help=HELP,
        description=HELP + ". auslan: SRC is the folder of session folders (adam1, john2, ...) of "
        "SIGNn.sign files; x, y, z of the right hand, median-filtered; empty files and cal* "
        "gestures skipped. msr: SRC is the folder of aAA_sSS_eEE_skeleton3D.txt files; the right "
        "hand is joint 12; all-zero files skipped, (0,0,0) frames become lost samples. The "
        "manifest has columns path,label,subject (paths relative to DIR) then session|repetition, "
        "source, frames.",
    )
    p.add_argument("kind", choices=("auslan", "msr"), help="dataset format")
    p.add_argument("src", metavar="SRC", help="dataset folder")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help=f"sample rate for t (default auslan {AUSLAN_RATE_HZ:g} Hz, an assumption: the "
                   f"glove's rate is undocumented; msr {MSR_RATE_HZ:g} Hz)")
    p.add_argument("--median", type=_odd, default=5, metavar="K",
                   help="auslan: median-filter kernel in frames against ultrasound spikes "
                   "(1 = raw; default 5)")
    p.add_argument("--joint", type=int, default=MSR_RIGHT_HAND, metavar="J",
                   help=f"msr: joint row 0..19 (default {MSR_RIGHT_HAND}, the right hand)")
    p.add_argument("--include-calibration", action="store_true",
                   help="auslan: also import the cal* calibration gestures")
    add_force(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.rate is not None and not args.rate > 0:
        raise CommandError(f"--rate must be positive, got {args.rate}")
    src = Path(args.src)
    if not src.is_dir():
        raise CommandError(f"{src}: no such folder")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CommandError(f"--out {out} exists and is not a folder")
    if out.resolve() == src.resolve():
        raise CommandError("--out must differ from the source folder")
    if src.resolve() in out.resolve().parents or out.resolve() in src.resolve().parents:
        raise CommandError("--out and the source folder must not contain one another")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise CommandError(f"output folder {out} exists; pass --force to replace it (its whole "
                           f"contents are replaced)")
    planned_outputs(args.kind, src, out, include_calibration=args.include_calibration)  # checks SRC
    def progress(items):  # type: ignore[no-untyped-def]
        return track(items, f"importing {args.kind}", "files")

    # All or nothing, like run: written into a hidden sibling that becomes --out when complete.
    with staged_dir(out, replace=args.force) as tmp:
        rep = import_dataset(args.kind, src, tmp, rate_hz=args.rate, median_kernel=args.median,
                             joint=args.joint, include_calibration=args.include_calibration,
                             progress=progress)
    rep = dataclasses.replace(rep, manifest=out / rep.manifest.name)
    labels = {e.label for e in rep.entries}
    subjects = {e.subject for e in rep.entries}
    print(f"wrote {len(rep.entries)} trajectories ({len(labels)} classes, {len(subjects)} subjects) "
          f"and {rep.manifest}")
    if rep.skipped:
        print(f"skipped {len(rep.skipped)} file(s):", file=sys.stderr)
        for f, why in rep.skipped[:20]:
            print(f"  {f}: {why}", file=sys.stderr)
    return 0
