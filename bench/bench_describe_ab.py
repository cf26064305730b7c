"""Benchmark: describe() per-call CPU of this checkout against another one, interleaved (issue 16).

The fixed cost of a short describe() is a few ms, and on this shared 2-core machine the load
moves it by more than a change is worth, so a before/after figure is only meaningful when both
sides run under the same load: this bench alternates fresh processes of this checkout and of
``--against DIR`` (a checkout with its own venv, ``DIR/.venv/bin/python``, e.g. from
``git archive REV | tar -x -C DIR`` and the README's venv lines), each process timing
describe() on the noisy scaled helix of bench_describe_speed.py at 30, 100, 200 and 1000
samples (median CPU of 60 calls, 20 at 1000, 3 up to 10⁵ and 2 above, after 5 warm-up calls (1
above 1000 samples), and the minor page faults per call; from 10⁵ samples also the tracemalloc
peak of one more call, in bytes per sample). Writes bench/results/describe_ab.md. Run:
python bench/bench_describe_ab.py --against DIR [--label REV] [--rounds 4] [--sizes 30 100 200 1000]
[--modes default compiled] (one side of this checkout per ``TRAJSIG_SHORT_KERNEL`` mode)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from trajsig.signature.atomic import atomic_write_text

SIZES = (30, 100, 200, 1000)
CHILD = """
import os, resource, statistics, sys, time, json, tracemalloc
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory
out = {}
for n in json.loads(sys.argv[1]):
    k = n / 200  # bench_describe_speed._scaled_helix
    c = curves.helix(n=n, turns=1.5 * k, duration=6.0 * k, beta=0.0)
    sigma = 5e-4 * extent(curves.helix(n=200, beta=0.0).xyz)
    tr = Trajectory(c.t, c.xyz + np.random.default_rng(1).normal(0.0, sigma, c.xyz.shape))
    for _ in range(5 if n <= 1000 else 1):
        describe(tr)
    calls = 60 if n < 1000 else 20 if n == 1000 else 3 if n <= 100_000 else 2
    f0, cpus = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, []
    for _ in range(calls):
        c0 = time.process_time()
        describe(tr)
        cpus.append(time.process_time() - c0)
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / calls
    peak = float("nan")
    if n >= 100_000:
        tracemalloc.start()
        describe(tr)
        peak = tracemalloc.get_traced_memory()[1] / n
        tracemalloc.stop()
    out[n] = [statistics.median(cpus) * 1e3, faults, peak]
print(json.dumps(out))
"""


def _run(python: str, sizes: tuple[int, ...], mode: str = "default") -> dict[int, list[float]]:
    """{N: [median ms CPU, faults per call, traced peak bytes per sample (NaN below 10⁵)]} of one
    fresh process of ``python`` (``mode``: its ``TRAJSIG_SHORT_KERNEL``, or ``default``: unset)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("TRAJSIG_SHORT_KERNEL", None)
    if mode != "default":
        env["TRAJSIG_SHORT_KERNEL"] = mode
    out = subprocess.run([python, "-c", CHILD, json.dumps(sizes)], check=True, capture_output=True,
                         text=True, env=env)
    return {int(k): v for k, v in json.loads(out.stdout).items()}


def _peak(runs: list[dict[int, list[float]]], n: int) -> str:
    """Median traced peak (bytes per sample) of one side's processes at ``n`` samples, or –."""
    peaks = [r[n][2] for r in runs if r[n][2] == r[n][2]]
    return f"{statistics.median(peaks):.0f}" if peaks else "–"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", required=True, type=Path, help="the other checkout (with .venv)")
    ap.add_argument("--label", default=None, help="name of the other checkout in the table")
    ap.add_argument("--rounds", type=int, default=4, help="process pairs (alternating)")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="samples per curve")
    ap.add_argument("--modes", nargs="+", default=["default"],
                    choices=("default", "auto", "numpy", "compiled"),
                    help="TRAJSIG_SHORT_KERNEL of this checkout's processes, one side each (default: unset)")
    args = ap.parse_args()
    theirs = args.label or str(args.against)
    sides = {theirs: (str(args.against / ".venv" / "bin" / "python"), "default")}
    for mode in args.modes:
        sides["this checkout" if args.modes == ["default"] else f"this, {mode}"] = (sys.executable, mode)
    runs: dict[str, list[dict[int, list[float]]]] = {k: [] for k in sides}
    load0 = os.getloadavg()[0]
    for r in range(args.rounds):
        for name in (list(sides) if r % 2 else list(sides)[::-1]):
            runs[name].append(_run(*sides[name][:1], tuple(args.sizes), sides[name][1]))
    load1 = os.getloadavg()[0]
    mine = [k for k in sides if k != theirs]

    def cell(name: str, n: int) -> str:
        v = [r[n][0] for r in runs[name]]
        return f"{statistics.median(v):.2f} ({min(v):.2f}–{max(v):.2f})"

    def faults(name: str, n: int) -> str:
        return f"{statistics.median(r[n][1] for r in runs[name]):.0f}"

    rows = []
    for n in args.sizes:
        b = statistics.median(r[n][0] for r in runs[theirs])
        rows.append(f"| {n} | {cell(theirs, n)} | " + " | ".join(
            f"{cell(k, n)} | {b / statistics.median(r[n][0] for r in runs[k]):.2f}×" for k in mine)
            + f" | {faults(theirs, n)} → " + " / ".join(faults(k, n) for k in mine)
            + f" | {_peak(runs[theirs], n)} → " + " / ".join(_peak(runs[k], n) for k in mine) + " |")
    modes = "" if args.modes == ["default"] else " --modes " + " ".join(args.modes)
    lines = [
        "# describe() per-call CPU, this checkout against another, processes alternating (issue 16)", "",
        f"`python bench/bench_describe_ab.py --against {args.against} --label {theirs} --rounds "
        f"{args.rounds} --sizes {' '.join(map(str, args.sizes))}{modes}`: {args.rounds} fresh processes "
        "per side, alternating; per process the median "
        "CPU of describe() on the noisy scaled helix (60 calls, 20 at 1000 samples, 3 to 10⁵, 2 above); "
        "below the median (range) over the processes (this checkout's sides by "
        "`TRAJSIG_SHORT_KERNEL`, `default` = unset). Machine load average at start / end: "
        f"{load0:.1f} / {load1:.1f} on {os.cpu_count()} cores (shared).", "",
        f"| N | {theirs} (ms CPU) | " + " | ".join(f"{k} (ms CPU) | speed-up" for k in mine)
        + " | minor page faults per call | traced peak, bytes/sample |",
        "| ---: | ---: |" + " ---: | ---: |" * len(mine) + " ---: | ---: |",
        *rows,
    ]
    atomic_write_text(Path(__file__).parent / "results" / "describe_ab.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
