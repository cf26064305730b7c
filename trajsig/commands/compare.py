"""``trajsig compare A B [--json]``: DTW distance between two signatures, or between two
trajectories' signatures plus their positional errors after rigid alignment."""

from __future__ import annotations

import argparse
import json
import zipfile
from pathlib import Path

import numpy as np

from trajsig.cli_common import add_force, check_outputs, positive_float
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.errors import FileFormatError, InputError
from trajsig.signature.signature_type import CHANNELS

HELP = "compare two signatures or two trajectories (DTW, ū = 2u/(P+Q), rigid-alignment errors)"


def _window(text: str) -> int | float:
    s = text.strip()
    try:
        if s.endswith("%"):
            v = float(s[:-1]) / 100.0
            if not 0 < v < 1:
                raise ValueError
            return v
        n = int(s)
        if n < 0:
            raise ValueError
        return n
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative number of samples or a percentage like 10%, got {text!r}") from None


def _length(text: str) -> str | float:
    if text in ("auto", "arc", "none"):
        return text
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected auto, arc, none or a positive length, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive length, got {text!r}")
    return v


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compare", help=HELP, description=HELP + ". Each input is a signature (CSV with "
        "t,kappa,kappa_s,tau,tau_s or NPZ) or a trajectory (CSV with t,x,y,z or NPZ); both must be "
        "of the same kind. Trajectories are described first (signature.estimation.describe).",
        epilog="JSON keys: u, ubar, normalized, path_length, n_a, n_b, ... and for trajectories rms, "
        "max (length unit of the input), n_pairs, correspondence, arc_length_ratio (B over A; A "
        "measured over the stretch paired with B when pairing by index or time; null if A has no "
        "length) and, when B carries the frame_orth_err column written by trajsig reproduce, "
        "frame_orth_err (max |F^T F - I| of B's frames).",
    )
    p.add_argument("a", metavar="A", help="reference signature or trajectory (.csv or .npz)")
    p.add_argument("b", metavar="B", help="signature or trajectory to compare with A")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--step", choices=("symmetric2", "symmetric1"), default="symmetric2",
                   help="DTW step pattern (default symmetric2: normalized = u/(P+Q) is a weighted mean)")
    p.add_argument("--window", type=_window, default=None, metavar="N|P%",
                   help="Sakoe-Chiba half-width in samples of B, or percent of the longer signature")
    p.add_argument("--open-begin", action="store_true",
                   help="subsequence DTW: A (partial) may start anywhere in B")
    p.add_argument("--open-end", action="store_true", help="subsequence DTW: A may end anywhere in B")
    p.add_argument("--arc-resample", action="store_true",
                   help="resample both signatures uniformly in arc length before DTW (needs speed)")
    p.add_argument("--metric", choices=("l2", "l1"), default="l2", help="local cost (default l2)")
    p.add_argument("--length", type=_length, default="auto", metavar="auto|arc|none|L",
                   help="length normalisation of the channels: arc = described arc length (auto: when "
                   "both have speed), none, or a fixed length L (default auto)")
    p.add_argument("--derivative", choices=("signed_sqrt", "linear"), default="signed_sqrt",
                   help="treatment of kappa_s and tau_s (default signed_sqrt)")
    p.add_argument("--bound", type=float, default=None, metavar="X0",
                   help="cap features with X0*arctan(x/X0) (default off)")
    p.add_argument("--estimator", default="polyfit", help="signature estimator for trajectories")
    p.add_argument("--correspondence", choices=("auto", "index", "time", "dtw"), default="auto",
                   help="position pairing for rms/max of trajectories: index (row k with row k), time (equal "
                   "time stamps), dtw (along the signature DTW path); default auto = index for equal "
                   "lengths, else time if the time stamps nest, else dtw. Use dtw for two independent "
                   "recordings")
    p.add_argument("--align-scale", action="store_true",
                   help="fit a similarity (with uniform scale) instead of a rigid motion")
    p.add_argument("--se-mask", type=positive_float, default=None, metavar="R",
                   help="leave out values whose standard error exceeds R x the channel's spread "
                        "(where kappa is, the whole sample): next to stops kappa can be 100x off "
                        "(default: off; needs *_se columns)")
    p.add_argument("--path-out", metavar="FILE.csv", default=None,
                   help="write the warping path (i,j,t_a,t_b) as CSV")
    add_force(p)
    p.set_defaults(func=run)


def file_kind(path: str) -> str:
    """``"signature"`` or ``"trajectory"`` from the file's columns/arrays; FileFormatError otherwise."""
    p = Path(path)
    if not p.exists():
        raise FileFormatError(f"{p}: no such file")
    if p.is_dir():
        raise FileFormatError(f"{p}: is a directory, expected a .csv or .npz file")
    if p.suffix.lower() == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:
                names = set(z.files)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise FileFormatError(f"{p}: not a readable NPZ file ({e})") from None
        if set(CHANNELS) <= names:
            return "signature"
        if {"t", "xyz"} <= names:
            return "trajectory"
        raise FileFormatError(f"{p}: NPZ holds neither a signature (t, kappa, ...) nor a trajectory (t, xyz)")
    try:
        with p.open(encoding="utf-8") as f:
            first = ""
            for line in f:
                if line.strip():
                    first = line
                    break
    except (OSError, UnicodeDecodeError) as e:
        raise FileFormatError(f"{p}: cannot read: {e}") from None
    if not first:
        raise FileFormatError(f"{p}: empty file")
    header = {h.strip() for h in first.split(",")}
    if "kappa" in header:
        return "signature"
    if {"x", "y", "z"} & header:
        return "trajectory"
    raise FileFormatError(
        f"{p}: no recognised header; expected a trajectory CSV (t,x,y,z,...) or a signature CSV "
        f"(t,kappa,kappa_s,tau,tau_s,...), got {first.strip()[:60]!r}")


def _path_csv(res) -> str:
    lines = ["i,j,t_a,t_b"]
    for (i, j), (ta, tb) in zip(res.path.tolist(), res.path_times.tolist(), strict=True):
        lines.append(f"{i},{j},{ta!r},{tb!r}")
    return "\n".join(lines) + "\n"


def reproduction_extras(a, b, res) -> dict[str, float | None]:
    """``arc_length_ratio`` (B over A) and, when B has the column, ``frame_orth_err`` for two
    trajectories (:mod:`reproduce.assess`). With index/time pairing, A is measured over the time
    span of its rows paired with B (a reproduction may cover only the described stretch)."""
    from trajsig.reproduce.assess import arc_length_ratio, frame_orth_error

    span = None
    if res.correspondence in ("index", "time") and res.pairs is not None and len(res.pairs):
        rows = res.pairs[:, 0]
        span = (float(a.t[rows.min()]), float(a.t[rows.max()]))
    ratio = arc_length_ratio(a, b, span)
    out: dict[str, float | None] = {"arc_length_ratio": ratio if np.isfinite(ratio) else None}
    orth = frame_orth_error(b)
    if orth is not None:
        out["frame_orth_err"] = orth
    return out


def _text(res, extras: dict[str, float | None]) -> str:
    out = [
        f"kind         {res.kind}",
        f"u            {res.u:.6g}",
        f"ubar         {res.ubar:.6g}   (2u/(P+Q), Wu & Li Eq. 15)",
        f"normalized   {res.normalized:.6g}",
        f"path_length  {res.path_length}   (P={res.n_a}, Q={res.n_b}, step {res.step})",
    ]
    if res.kind == "trajectory":
        out += [
            f"rms          {res.rms:.6g}   (after {'similarity' if res.align_scale != 1.0 else 'rigid'} "
            f"alignment, {res.n_pairs} pairs by {res.correspondence})",
            f"max          {res.max:.6g}",
        ]
    ratio = extras.get("arc_length_ratio")
    if "arc_length_ratio" in extras:
        out.append("arc_length_ratio " + ("n/a (A has no length)" if ratio is None else f"{ratio:.6g}")
                   + "   (B over A)")
    if extras.get("frame_orth_err") is not None:
        out.append(f"frame_orth_err {extras['frame_orth_err']:.3g}   (max |F^T F - I| of B's frames)")
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    from trajsig.signature.matching.compare import compare_signatures, compare_trajectories
    from trajsig.signature.matching.dtw_cost import FeatureScaling

    if args.path_out is not None:
        check_outputs([args.path_out], [args.a, args.b], args.force)
    if (args.open_begin or args.open_end) and args.window is not None:
        raise InputError("--window cannot be combined with --open-begin/--open-end")
    kind_a, kind_b = file_kind(args.a), file_kind(args.b)
    if kind_a != kind_b:
        raise InputError(f"{args.a} is a {kind_a} but {args.b} is a {kind_b}; give two of the same kind")
    scaling = FeatureScaling(length=args.length, derivative=args.derivative, bound=args.bound)
    need_path = args.path_out is not None
    extras: dict[str, float | None] = {}
    if kind_a == "signature":
        from trajsig.signature.signature_io import load_signature

        sa, sb = load_signature(args.a), load_signature(args.b)
        for name, s in ((args.a, sa), (args.b, sb)):
            if not np.isfinite(s.values).any(axis=1).any():
                raise InputError(f"{name}: signature has no sample with a finite value")
        res = compare_signatures(sa, sb, scaling=scaling, step=args.step, window=args.window,
                                 open_begin=args.open_begin, open_end=args.open_end,
                                 metric=args.metric, return_path=need_path,
                                 arc_resample=args.arc_resample, se_mask=args.se_mask)
    else:
        from trajsig.signature.errors import TooShortError
        from trajsig.signature.matching.compare import MIN_VALID_SAMPLES
        from trajsig.signature.trajectory_io import load_trajectory

        ta, tb = load_trajectory(args.a), load_trajectory(args.b)
        for name, t in ((args.a, ta), (args.b, tb)):
            if t.n_valid == 0:
                raise TooShortError(f"{name}: trajectory has no valid sample (all positions are empty/NaN)")
            if t.n_valid < MIN_VALID_SAMPLES:
                raise TooShortError(f"{name}: trajectory has {t.n_valid} valid samples; at least "
                                    f"{MIN_VALID_SAMPLES} are needed")
        res = compare_trajectories(ta, tb, estimator=args.estimator, scaling=scaling, step=args.step,
                                   window=args.window, metric=args.metric,
                                   correspondence=args.correspondence, align_scale=args.align_scale,
                                   open_begin=args.open_begin, open_end=args.open_end,
                                   arc_resample=args.arc_resample, return_path=need_path,
                                   se_mask=args.se_mask, names=(args.a, args.b))
        extras = reproduction_extras(ta, tb, res)
    if args.path_out is not None:
        atomic_write_text(args.path_out, _path_csv(res))
    if args.json:
        print(json.dumps({**res.to_dict(), **extras}, allow_nan=False))
    else:
        print(_text(res, extras))
    return 0
