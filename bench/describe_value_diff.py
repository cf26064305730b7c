"""How far describe()'s values move between two checkouts or modes: the companion of
check_describe_bits.py for changes that are not bit-for-bit (issue 16, session 13).

``save OUT.npz [--mode numpy|compiled|auto]`` describes every case of
:func:`check_describe_bits.cases` (the same 274 curves and Auslan recordings) and stores every
channel and standard error, the flags and the parameters; ``diff A.npz B.npz`` prints per channel
the cases that differ, the largest |a − b| relative to the channel's scale in that case (its
largest finite |a|; for κ_s, τ_s at least κ², for τ at least κ, so a zero channel has a scale) and
relative to its standard error at that sample (a − b over a's ``<channel>_se``), NaN patterns that
changed, and the cases whose parameters or flags changed. Run the older checkout's ``save`` with
its own interpreter (its ``.venv/bin/python``, its directory as the working directory) and this
file's path::

    python bench/describe_value_diff.py save /tmp/new.npz --mode numpy
    (cd OLD && .venv/bin/python NEW/bench/describe_value_diff.py save /tmp/old.npz --mode numpy)
    python bench/describe_value_diff.py diff /tmp/old.npz /tmp/new.npz
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from check_describe_bits import cases

CHANNELS = ("kappa", "kappa_s", "tau", "tau_s", "speed")
SES = tuple(f"{c}_se" for c in CHANNELS)


def save(out: Path, mode: str | None) -> None:
    """Describe every case (``mode`` the short-kernel mode) and store the arrays in ``out``."""
    from trajsig.signature.estimation import short_path
    from trajsig.signature.estimation.describe import describe

    if mode is not None:
        short_path.set_mode(mode)
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, object] = {}
    for name, traj in cases():
        try:
            sig = describe(traj)
        except ValueError as e:
            meta[name] = f"error: {type(e).__name__}: {e}"
            continue
        for f in CHANNELS + SES:
            arrays[f"{name}|{f}"] = np.asarray(getattr(sig, f), dtype=np.float64)
        meta[name] = {"params": json.loads(json.dumps(dict(sig.params), default=str)),
                      "flags": {k: np.flatnonzero(v).tolist() for k, v in sig.flags.items()}}
    arrays["__meta__"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(out)
    print(f"{len(meta)} cases -> {out}")


def noise_free(name: str) -> bool:
    """Whether a case of :func:`check_describe_bits.cases` is a test curve without noise (its σ̂
    is rounding, ~1e-16 of the extent, so are its standard errors)."""
    return not name.startswith("auslan/") and name.endswith("/0")


def diff(a_path: Path, b_path: Path) -> list[str]:
    """The tables of :func:`save` files ``a_path`` against ``b_path`` (module docstring): every
    case, then without the noise-free test curves (:func:`noise_free`)."""
    a, b = np.load(a_path, allow_pickle=False), np.load(b_path, allow_pickle=False)
    ma = json.loads(a["__meta__"].tobytes())
    mb = json.loads(b["__meta__"].tobytes())
    names = sorted(ma.keys() & mb.keys())
    noisy = [n for n in names if not noise_free(n)]
    return (["All cases:", "", *_table(a, b, ma, names), "", "Without the noise-free test curves:", "",
             *_table(a, b, ma, noisy), "", *_summary(ma, mb, names)])


def _table(a, b, ma: dict, names: list[str]) -> list[str]:
    """The per-channel rows of :func:`diff` over ``names``."""
    rows = []
    for ch in CHANNELS + SES:
        differ, rel, per_se, nan_changed = 0, 0.0, 0.0, 0
        for name in names:
            if isinstance(ma[name], str) or f"{name}|{ch}" not in b:
                continue
            x, y = a[f"{name}|{ch}"], b[f"{name}|{ch}"]
            if np.array_equal(x, y, equal_nan=True):
                continue
            differ += 1
            if not np.array_equal(np.isnan(x), np.isnan(y)):
                nan_changed += 1
            ok = np.isfinite(x) & np.isfinite(y)
            if not ok.any():
                continue
            scale = float(np.max(np.abs(x[ok])))
            base = ch.removesuffix("_se")
            kap = a[f"{name}|kappa"]
            kmax = float(np.nanmax(np.abs(kap))) if np.isfinite(kap).any() else 0.0
            if base in ("kappa_s", "tau_s"):
                scale = max(scale, kmax**2)
            elif base == "tau":
                scale = max(scale, kmax)
            d = np.abs(x[ok] - y[ok])
            rel = max(rel, float(np.max(d)) / scale) if scale > 0 else rel
            if not ch.endswith("_se"):
                se = a[f"{name}|{ch}_se"][ok]
                good = np.isfinite(se) & (se > 0)
                if good.any():
                    per_se = max(per_se, float(np.max(d[good] / se[good])))
        rows.append(f"| {ch} | {differ} | {rel:.1e} | {'–' if ch.endswith('_se') else f'{per_se:.1e}'} | "
                    f"{nan_changed} |")
    return ["| channel | cases differing | largest diff / scale | largest diff / se | NaN pattern changed |",
            "| --- | ---: | ---: | ---: | ---: |", *rows]


def _summary(ma: dict, mb: dict, names: list[str]) -> list[str]:
    """The parameter, flag and error line of :func:`diff`."""
    params = sum(1 for n in names if not isinstance(ma[n], str) and ma[n]["params"] != mb[n]["params"])
    flags = sum(1 for n in names if not isinstance(ma[n], str) and ma[n]["flags"] != mb[n]["flags"])
    errors = sum(1 for n in names if isinstance(ma[n], str) != isinstance(mb[n], str)
                 or (isinstance(ma[n], str) and ma[n] != mb[n]))
    keys = sorted({k for n in names if not isinstance(ma[n], str) and ma[n]["params"] != mb[n]["params"]
                   for k in ma[n]["params"] if ma[n]["params"][k] != mb[n]["params"].get(k)})
    return [f"{len(names)} cases; parameters differ in {params} ({', '.join(keys) or 'none'}), flags in "
            f"{flags}, errors in {errors}; only in one file: {len(ma.keys() ^ mb.keys())}."]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("save", help="describe every case and store its arrays")
    s.add_argument("out", type=Path)
    s.add_argument("--mode", choices=("auto", "numpy", "compiled"), default=None)
    d = sub.add_parser("diff", help="per-channel differences of two saved files")
    d.add_argument("a", type=Path)
    d.add_argument("b", type=Path)
    args = p.parse_args(argv)
    if args.cmd == "save":
        save(args.out, args.mode)
    else:
        print("\n".join(diff(args.a, args.b)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
