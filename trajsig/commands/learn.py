"""``trajsig learn --manifest train.csv -o model.npz``: one GMM class model per label (Wu & Li
2010, Sections 2.3 and 3.2) plus the training signatures as DTW templates.

With ``--workers N`` or ``--scheduler ADDRESS`` the trajectories are described and the class
models fitted as Dask tasks (:mod:`trajsig.describe_manifest`); the model file is the same.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from trajsig import __version__
from trajsig.cli_common import (
    CommandError,
    add_allow_outside,
    add_cluster_arguments,
    add_force,
    check_outputs,
    cluster_options,
    float_list,
    int_at_least,
    non_negative_int,
    positive_float,
    positive_int,
    positive_or_inf,
    printable,
)
from trajsig.describe_manifest import describe_entries
from trajsig.importers import ManifestEntry, read_manifest
from trajsig.signature.classes import (
    DEFAULT_COMPONENTS,
    NORMALISATIONS,
    fit_class_models,
    save_models,
)
from trajsig.signature.classes.classify import DEFAULT_WINDOW, dtw_options
from trajsig.signature.estimation.options import MAX_REL_SE, DescribeOptions, Estimator
from trajsig.signature.limits import check_samples
from trajsig.signature.matching.dtw_cost import FeatureScaling
from trajsig.signature.smoothing import make_step
from trajsig.signature.trajectory_io import load_trajectory

if TYPE_CHECKING:
    from distributed import Client

HELP = "learn GMM class models (+ DTW templates) from a manifest of labelled trajectories"


def components_arg(text: str) -> tuple[int, int]:
    """``K`` or ``MIN-MAX`` (also ``MIN..MAX``) → (min, max)."""
    s = text.replace("..", "-").strip()
    try:
        parts = [int(x) for x in s.split("-")] if "-" in s else [int(s)] * 2
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K or MIN-MAX, got {text!r}") from None
    if len(parts) != 2 or parts[0] < 1 or parts[1] < parts[0]:
        raise argparse.ArgumentTypeError(f"expected 1 <= MIN <= MAX, got {text!r}")
    return parts[0], parts[1]


def fraction(text: str) -> float:
    """argparse type: a fraction in (0, 1], also written as a percentage (``10%``)."""
    try:
        v = float(text.rstrip("%")) / (100.0 if text.endswith("%") else 1.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], got {text!r}") from None
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in (0, 1], got {text!r}")
    return v


def add_describe_arguments(parser: argparse.ArgumentParser) -> None:
    """Signature-estimator options (``signature.estimation.describe``) stored in the model."""
    g = parser.add_argument_group("description (signature.estimation.describe)")
    g.add_argument("--estimator", choices=[m.value for m in Estimator], default=Estimator.POLYFIT.value,
                   help="signature estimator (default polyfit)")
    g.add_argument("--window", type=int, default=None, metavar="W",
                   help="polyfit window in samples (odd; default chosen from the noise level)")
    g.add_argument("--degree", type=int, default=None, metavar="P", help="polyfit degree (>= 4)")
    g.add_argument("--max-rel-se", type=positive_or_inf, default=MAX_REL_SE, metavar="R",
                   help="polyfit: report tau (and tau_s) only where its standard error is at most "
                   "R x sqrt(kappa^2 + tau^2) "
                   "(default inf: every defined tau is kept)")
    g.add_argument("--max-gap", type=int, default=3, metavar="G",
                   help="fill gaps of up to G lost samples; longer gaps: the longest segment is used")
    g.add_argument("--smooth", choices=("none", "wavelet", "moving-average"), default="none",
                   help="smooth each trajectory before describing it (signature.smoothing defaults; "
                   "default none)")


def add_recognition_arguments(parser: argparse.ArgumentParser) -> None:
    """Recognition features and invariance of ``classify --method dtw`` (stored in the model)."""
    from trajsig.signature.classes.motion_classifier import DEFAULT_SPEC
    from trajsig.signature.matching.motion_features import FEATURE_SETS, INVARIANCES

    g = parser.add_argument_group("recognition (classify --method dtw; docs/matching.md)")
    g.add_argument("--features", choices=FEATURE_SETS, default=None,
                   help=f"what DTW matches: positions (rotation-aligned per pair under yaw/rotation), "
                   f"positions + invariant channels, invariant channels only, or the paper's signature "
                   f"(default {DEFAULT_SPEC.features}, chosen by bench/recog_tuning.py)")
    g.add_argument("--invariance", choices=INVARIANCES, default=None,
                   help=f"rotations recognition ignores: none, yaw (about the vertical; needs the up "
                   f"direction) or rotation (all); translation is always removed (default "
                   f"{DEFAULT_SPEC.invariance})")
    g.add_argument("--up", default=None, metavar="X,Y,Z",
                   help="up direction of recordings whose manifest row has no 'up' column value "
                   "(default +y: MSR Action3D, Auslan PowerGlove; OpenCV camera frames: 0,-1,0)")


def recognition_spec(args: argparse.Namespace):
    """The :class:`FeatureSpec` of ``--features``/``--invariance`` (tuned defaults per invariance),
    or None for ``--features signature``."""
    from trajsig.signature.classes.motion_classifier import DEFAULT_SPEC, TUNED_SPECS

    if args.features == "signature":
        return None
    inv = args.invariance or DEFAULT_SPEC.invariance
    spec = TUNED_SPECS[inv]
    try:
        return spec if args.features is None else dataclasses.replace(spec, features=args.features)
    except ValueError as e:
        raise CommandError(str(e)) from None


def load_recordings(entries: Sequence[ManifestEntry], up: str | None):
    """One :class:`Recording` per manifest row (the row's ``up`` column, else ``up``, else +y)."""
    from trajsig.signature.classes.motion_classifier import Recording
    from trajsig.signature.matching.motion_features import parse_up

    recs = []
    for e in entries:
        traj = load_trajectory(e.resolve())
        try:
            u = parse_up(e.extra.get("up") or up)
        except ValueError as ex:
            raise CommandError(f"{e.path}: {ex}") from None
        recs.append(Recording(traj.t, traj.xyz, tuple(float(x) for x in u)))
    return recs


def motion_templates(entries: Sequence[ManifestEntry], spec, window: float, up: str | None):
    """(MotionTemplate tuple, recognition options) of the manifest rows; rows whose recording has
    fewer than 2 valid samples are left out with a warning."""
    from trajsig.signature.classes.model_set import MotionTemplate
    from trajsig.signature.classes.motion_classifier import MotionClassifier, recording_features

    feats, keep = [], []
    for e, rec in zip(entries, load_recordings(entries, up), strict=True):
        try:
            feats.append(recording_features(rec, spec))
            keep.append(e)
        except ValueError as ex:
            print(f"trajsig learn: warning: no recognition template for {e.path}: {ex}", file=sys.stderr)
    if not keep:
        raise CommandError("no recording has 2 valid samples for a recognition template")
    clf = MotionClassifier.from_features(feats, [e.label for e in keep], spec=spec, window=window)
    tmpl = tuple(MotionTemplate(e.label, e.path, f) for e, f in zip(keep, feats, strict=True))
    return tmpl, {**clf.options(), "up": None if up is None else list(map(float, parse_up_text(up)))}


def parse_up_text(up: str) -> tuple[float, float, float]:
    """``--up`` text as a unit vector (one-line error otherwise)."""
    from trajsig.signature.matching.motion_features import parse_up

    try:
        return tuple(float(x) for x in parse_up(up))  # type: ignore[return-value]
    except ValueError as e:
        raise CommandError(f"--up: {e}") from None


def describe_options_from(args: argparse.Namespace) -> DescribeOptions:
    """The describe options of ``--estimator``/``--max-gap``/``--window``/``--degree``/``--smooth``."""
    smooth = getattr(args, "smooth", "none")
    try:
        return DescribeOptions(estimator=args.estimator, max_gap=int(args.max_gap), window=args.window,
                               degree=args.degree, smooth=() if smooth == "none" else (make_step(smooth),),
                               max_rel_se=getattr(args, "max_rel_se", MAX_REL_SE))
    except ValueError as e:
        raise CommandError(str(e)) from None


def _map_on(client: Client):
    """``map_fn`` for :func:`fit_class_models`: one Dask task per class, results in order."""
    from trajsig.distributed import map_ordered

    def map_fn(fn, jobs):
        try:
            return map_ordered(fn, jobs, client=client, chunks_per_worker=len(jobs))
        except RuntimeError as e:
            raise CommandError(f"fitting the class models: {e}") from None

    return map_fn


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "learn", help=HELP,
        description=HELP + ". Each trajectory is described (signature.estimation.describe); per label a "
        "Gaussian mixture over [time, kappa, kappa_s, tau, tau_s, speed] rows (time-normalised, "
        "length-normalised, asinh-scaled; optionally DTW-aligned to the class medoid) is fitted "
        "with the number of components chosen by BIC. The model file (NPZ, no pickles) also holds "
        "the training recordings as templates for 'trajsig classify --method dtw': by default "
        "positions matched by DTW with a rotation about the vertical fitted per pair (see "
        "--features, --invariance).",
    )
    p.add_argument("--manifest", required=True, help="CSV with columns path,label[,subject,...]")
    p.add_argument("-o", "--output", required=True, help="model file (.npz)")
    g = p.add_argument_group("class models (GMM)")
    g.add_argument("--components", type=components_arg, default=DEFAULT_COMPONENTS, metavar="MIN-MAX",
                   help=f"mixture components searched by BIC (default {DEFAULT_COMPONENTS[0]}-"
                   f"{DEFAULT_COMPONENTS[1]}; capped at the class's number of instances)")
    g.add_argument("--align", action="store_true",
                   help="DTW-align each class's instances to its medoid first")
    g.add_argument("--normalise", choices=NORMALISATIONS, default="length",
                   help="length: dimensionless, scale-invariant rows (default); none: absolute units")
    g.add_argument("--n-points", type=int_at_least(2), default=None, metavar="N",
                   help="rows per instance (default: median described length)")
    g.add_argument("--seed", type=non_negative_int, default=0, help="random seed of the GMM fit (default 0)")
    g.add_argument("--se-weighting", action="store_true",
                   help="fit and score the class models with the signatures' standard errors "
                        "(extreme deconvolution; uncertain rows count less; docs/matching.md)")
    d = p.add_argument_group("DTW templates")
    d.add_argument("--dtw-window", type=fraction, default=DEFAULT_WINDOW, metavar="F",
                   help="Sakoe-Chiba half-width as a fraction of the query length (default 0.1)")
    d.add_argument("--dtw-bound", type=positive_float, default=1.0, metavar="X0",
                   help="cap the scaled DTW features with X0*arctan(x/X0) against curvature spikes "
                   "(default 1, in robust-scale units)")
    d.add_argument("--arc-resample", action="store_true",
                   help="resample signatures uniformly in arc length before DTW (removes timing "
                   "differences; bench/results/signature_tuning.md)")
    d.add_argument("--dtw-weights", type=float_list(4, "--dtw-weights"), default=None,
                   metavar="WK,WKS,WT,WTS", help="channel weights of kappa, kappa_s, tau, tau_s in the DTW "
                   "cost (default 1,1,1,1; 1,0,0,0 matches on curvature alone)")
    d.add_argument("--k", type=positive_int, default=1, help="neighbours for the DTW vote (default 1)")
    d.add_argument("--no-templates", action="store_true", help="do not store DTW templates")
    add_recognition_arguments(p)
    add_describe_arguments(p)
    p.add_argument("--strict", action="store_true",
                   help="fail on a trajectory that cannot be described (default: skip it with a warning)")
    add_allow_outside(p)
    add_force(p)
    add_cluster_arguments(
        p, title="Dask (default: everything in this process)", shared="the manifest's files",
        workers_help="describe and fit on N local worker processes, one thread each")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if Path(args.output).suffix.lower() != ".npz":
        raise CommandError(f"-o {args.output}: the model file must end in .npz")
    check_outputs([args.output], [args.manifest], args.force)
    entries = read_manifest(args.manifest, allow_outside=args.allow_outside_paths)
    if args.n_points is not None:  # rows of every instance, refused before allocating
        check_samples(args.n_points * len(entries), f"--n-points {args.n_points} x {len(entries)} files")
    check_outputs([args.output], [args.manifest, *(e.resolve() for e in entries)], args.force)
    opts = describe_options_from(args)
    cluster = cluster_options(args, local_by_default=False)
    with contextlib.ExitStack() as stack:
        client = None
        if cluster is not None:
            from trajsig.distributed import dask_client

            client = stack.enter_context(dask_client(cluster))
        return _learn(args, entries, opts, client)


def _learn(args: argparse.Namespace, entries: Sequence[ManifestEntry], opts: DescribeOptions,
           client: Client | None) -> int:
    """Describe, fit and save (on ``client``'s cluster, or in this process for None)."""
    sigs, skipped = describe_entries(entries, opts, strict=args.strict, what="describing", client=client)
    keep = [(e, s) for e, s in zip(entries, sigs, strict=True) if s is not None]
    if not keep:
        raise CommandError(f"{args.manifest}: no trajectory could be described "
                           f"(first problem: {skipped[0][0]}: {skipped[0][1]})")
    for path, why in skipped[:10]:
        print(printable(f"trajsig learn: warning: skipped {path}: {why}"), file=sys.stderr)
    if len(skipped) > 10:
        print(f"trajsig learn: warning: skipped {len(skipped) - 10} more", file=sys.stderr)
    s_list = [s for _, s in keep]
    labels = [e.label for e, _ in keep]
    names = [e.path for e, _ in keep]
    base = FeatureScaling(length="arc", bound=args.dtw_bound)
    if args.dtw_weights is not None:
        if min(args.dtw_weights) < 0 or sum(args.dtw_weights) <= 0:
            raise CommandError("--dtw-weights must be non-negative and not all 0")
        base = FeatureScaling(length="arc", bound=args.dtw_bound, weights=tuple(args.dtw_weights))
    dtw_opts = dtw_options(s_list, window=args.dtw_window, k=args.k, base=base,
                           arc_resample=args.arc_resample)
    spec = recognition_spec(args)
    if args.up is not None:
        parse_up_text(args.up)
    mtmpl, recog = (), {"features": "signature"}
    if spec is not None and not args.no_templates:
        mtmpl, recog = motion_templates(entries, spec, args.dtw_window, args.up)
    try:
        models = fit_class_models(
            s_list, labels, names=names, keep_templates=not args.no_templates,
            motion_templates=mtmpl, recognition=recog,
            describe_options=opts.to_json(),
            dtw_options=dtw_opts, components=args.components, normalise=args.normalise,
            align=args.align, n_points=args.n_points, random_state=args.seed,
            se_weighting=args.se_weighting, map_fn=None if client is None else _map_on(client),
            metadata={"trajsig_version": __version__, "manifest": str(args.manifest),
                      "n_trajectories": len(keep), "n_skipped": len(skipped)})
    except ValueError as e:
        raise CommandError(str(e)) from None
    save_models(models, args.output)
    ks = [m.n_components for m in models.models.values()]
    print(f"learnt {len(models.models)} class models from {len(keep)} trajectories "
          f"({len(skipped)} skipped; components {min(ks)}-{max(ks)}) -> {args.output}")
    return 0
