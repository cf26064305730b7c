"""``trajsig classify --model model.npz --manifest test.csv -o predictions.csv``: recognise each
trajectory by DTW nearest neighbour over signatures or by class-model likelihood."""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from pathlib import Path

from trajsig.cli_common import (
    CommandError,
    add_allow_outside,
    add_force,
    check_outputs,
    positive_int,
    printable,
    spreadsheet_safe,
)
from trajsig.commands.learn import fraction
from trajsig.describe_manifest import describe_entries
from trajsig.importers import read_manifest
from trajsig.parallel import parallel_map
from trajsig.progress import track
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.classes import load_models
from trajsig.signature.classes.classify import METHODS, DTWClassifier, classify
from trajsig.signature.estimation.options import DescribeOptions

HELP = "classify trajectories by signature DTW nearest neighbour or class-model likelihood"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "classify", help=HELP,
        description=HELP + ". Each trajectory of the manifest is described like the training "
        "data. Output CSV columns: path,label,predicted,score then method,neighbour (score: "
        "dtw = average DTW distance ubar to the nearest template, lower is closer; likelihood = "
        "mean log-density per row, higher is more typical). Prints the accuracy when the "
        "manifest has labels. A trajectory that cannot be described gets an empty prediction.",
    )
    p.add_argument("--model", required=True, help="class-model file from 'trajsig learn' (.npz)")
    p.add_argument("--manifest", required=True, help="CSV with a path column (label optional)")
    p.add_argument("-o", "--output", required=True, help="predictions CSV")
    p.add_argument("--method", choices=METHODS, default="dtw", help="dtw (default) or likelihood")
    p.add_argument("--up", default=None, metavar="X,Y,Z",
                   help="up direction of recordings whose manifest row has no 'up' value (default: "
                   "the model's, else +y)")
    p.add_argument("--k", type=positive_int, default=None,
                   help="dtw: neighbours voting (default: the model's)")
    p.add_argument("--dtw-window", type=fraction, default=None, metavar="F",
                   help="dtw: window as a fraction of the query length (default: the model's)")
    add_allow_outside(p)
    add_force(p)
    p.set_defaults(func=run)


def motion_predictions(models, entries, args: argparse.Namespace) -> list:
    """Predictions of position-based recognition (no description needed), one per entry."""
    from trajsig.commands.learn import load_recordings, parse_up_text
    from trajsig.signature.classes.motion_classifier import MotionClassifier

    opts = dict(models.recognition)
    mt = models.motion_templates
    try:
        clf = MotionClassifier.from_options(
            {**opts, "window": args.dtw_window or opts.get("window")},
            [t.features for t in mt], [t.label for t in mt], [t.name for t in mt])
    except ValueError as e:
        raise CommandError(f"{args.model}: {e}") from None
    up = args.up or (",".join(map(str, opts["up"])) if opts.get("up") else None)
    if up is not None:
        parse_up_text(up)
    preds = []
    recs = load_recordings(entries, up)
    for e, (pred, err) in track(zip(entries, parallel_map(clf.classify, recs), strict=True),
                                "matching (motion)", "trajectories", total=len(entries)):
        if err is not None:
            print(printable(f"trajsig classify: warning: {e.path}: {err}"), file=sys.stderr)
        preds.append(pred)
    return preds



def signature_predictions(models, entries, args: argparse.Namespace) -> list:
    """Predictions by signature DTW or class likelihood (each query described like the training data)."""
    clf = None
    if args.method == "dtw":
        try:
            clf = DTWClassifier.from_models(models, window=args.dtw_window, k=args.k)
        except ValueError as e:
            raise CommandError(f"{args.model}: {e}") from None
    try:
        options = DescribeOptions.from_json(models.describe_options)
    except ValueError as e:
        raise CommandError(f"{args.model}: {e}") from None
    sigs, skipped = describe_entries(entries, options, what="describing")
    for path, why in skipped[:10]:
        print(printable(f"trajsig classify: warning: cannot describe {path}: {why}"), file=sys.stderr)
    preds = []

    def one(sig):
        return None if sig is None else classify(sig, models, args.method, dtw_classifier=clf)

    for e, (pred, err) in track(zip(entries, parallel_map(one, sigs), strict=True),
                                f"matching ({args.method})", "trajectories", total=len(entries)):
        if err is not None:
            print(printable(f"trajsig classify: warning: {e.path}: {err}"), file=sys.stderr)
        preds.append(pred)
    return preds


def run(args: argparse.Namespace) -> int:
    check_outputs([args.output], [args.model, args.manifest], args.force)
    models = load_models(args.model)
    entries = read_manifest(args.manifest, require_label=False, allow_outside=args.allow_outside_paths)
    # The manifest's rows are inputs too: -o must not replace one of the listed trajectories.
    check_outputs([args.output], [args.model, args.manifest, *(e.resolve() for e in entries)], args.force)
    motion = (args.method == "dtw" and models.motion_templates
              and models.recognition.get("features", "signature") != "signature")
    preds = (motion_predictions if motion else signature_predictions)(models, entries, args)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["path", "label", "predicted", "score", "method", "neighbour"])
    n_lab = n_ok = 0
    for e, pred in zip(entries, preds, strict=True):
        score = "" if pred is None or not math.isfinite(pred.score) else repr(float(pred.score))
        # Text cells are spreadsheet-safe (a label '=cmd|...' must not become a formula).
        w.writerow([spreadsheet_safe(e.path), spreadsheet_safe(e.label),
                    "" if pred is None else spreadsheet_safe(pred.label), score, args.method,
                    "" if pred is None or pred.neighbour is None else spreadsheet_safe(str(pred.neighbour))])
        if e.label:
            n_lab += 1
            n_ok += int(pred is not None and pred.label == e.label)
    atomic_write_text(Path(args.output), out.getvalue())
    msg = f"classified {len(entries)} trajectories ({args.method}) -> {args.output}"
    if n_lab:
        msg += f"; accuracy {n_ok}/{n_lab} = {n_ok / n_lab:.3f}"
        unknown = {e.label for e in entries if e.label} - set(models.labels)
        if unknown:
            msg += f" ({len(unknown)} test label(s) not in the model)"
    else:
        msg += "; no labels in the manifest (no 'label' column or all empty): accuracy not computed"
    print(printable(msg))
    return 0
