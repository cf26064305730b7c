"""Benchmark: describe()'s stages at 200 samples, this checkout against another, processes
alternating (issue 16).

Each fresh process describes the noisy scaled helix of bench_describe_speed.py (200 samples) 10
times to warm up, then 100 times under cProfile, and reports the cumulative time per call of
the named stages (cProfile's own overhead is in both sides alike) and the median CPU of 60
unprofiled calls; then 60 calls with the main stages timed by wrappers (no profiler: the time of
each stage per call, ``TIMED``). This checkout runs twice per round, with the window choice on numpy and on
its compiled kernels (``TRAJSIG_SHORT_KERNEL``); the other checkout as it is. Writes
bench/results/describe_stages.md. Run:
python bench/bench_describe_stages.py --against DIR [--label REV] [--rounds 3]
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

STAGES = ("choose_windows", "_edge_choice", "edge_sq_table", "_interior_sq", "rounding_could_flip",
          "noise_sigma", "first_best", "windows", "_binormals", "fit_columns", "standard_errors",
          "_curvature_edge", "__post_init__")
CHILD = """
import cProfile, importlib, json, os, pstats, statistics, sys, time
import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory
c = curves.helix(n=200, turns=1.5, duration=6.0, beta=0.0)
sigma = 5e-4 * extent(c.xyz)
tr = Trajectory(c.t, c.xyz + np.random.default_rng(1).normal(0.0, sigma, c.xyz.shape))
for _ in range(10):
    describe(tr)
cpus = []
for _ in range(60):
    c0 = time.process_time()
    describe(tr)
    cpus.append(time.process_time() - c0)
pr = cProfile.Profile()
pr.enable()
for _ in range(100):
    describe(tr)
pr.disable()
out = {"describe": statistics.median(cpus) * 1e3}
stages = set(json.loads(sys.argv[1]))
for (path, line, name), row in pstats.Stats(pr).stats.items():
    if name in stages and "/signature/" in path:
        out[name] = out.get(name, 0.0) + row[3] * 10  # cumulative s per 100 calls -> ms per call
acc = {}
for mod, name, label in json.loads(sys.argv[2]):  # unprofiled: each stage timed by a wrapper
    m = importlib.import_module(mod)
    f = getattr(m, name, None)
    if f is None:
        continue
    def timed(*a, _f=f, _label=label, **k):
        c0 = time.process_time()
        try:
            return _f(*a, **k)
        finally:
            acc[_label] = acc.get(_label, 0.0) + time.process_time() - c0
    setattr(m, name, timed)
per = {}
for _ in range(60):
    acc.clear()
    c0 = time.process_time()
    describe(tr)
    per.setdefault("describe (timed)", []).append(time.process_time() - c0)
    for k, v in acc.items():
        per.setdefault(k, []).append(v)
out.update({k: statistics.median(v) * 1e3 for k, v in per.items()})
print(json.dumps(out))
"""
TIMED = (  # (module, attribute, label): the stages timed unprofiled, each by a wrapper in its caller
    ("trajsig.signature.estimation.describe", "noise_sigma", "noise level (noise_sigma)"),
    ("trajsig.signature.estimation.describe", "choose_windows", "window choice (choose_windows)"),
    ("trajsig.signature.estimation.window_choice", "_interior_sq", "· interior measurement, 2 passes"),
    ("trajsig.signature.estimation.window_choice", "rounding_could_flip", "· rounding check (compiled)"),
    ("trajsig.signature.estimation.window_choice", "first_best", "· interior choices (first_best)"),
    ("trajsig.signature.estimation.window_choice", "_split_edges", "· measured edge choice (_split_edges)"),
    ("trajsig.signature.estimation.window_edge", "edge_sq_table", "·· edge table (edge_sq_table)"),
    ("trajsig.signature.estimation.window_edge", "_edge_scores", "·· edge scores (_edge_scores)"),
    ("trajsig.signature.estimation.window_choice", "_binormals", "· binormals"),
    ("trajsig.signature.estimation.describe", "fit_columns", "local fits (fit_columns)"),
    ("trajsig.signature.estimation.describe", "invariants", "invariants"),
    ("trajsig.signature.estimation.describe", "_curvature_edge", "curvature edge refit"),
    ("trajsig.signature.estimation.describe", "standard_errors", "standard errors"),
    ("trajsig.signature.estimation.describe", "smoothed_torsion", "τ smoothing"),
    ("trajsig.signature.estimation.describe", "Signature", "Signature (checks)"),
)


def _run(python: str, env: dict[str, str]) -> dict[str, float]:
    """{stage: ms per call (profiled), 'describe': median ms CPU unprofiled} of one fresh process."""
    out = subprocess.run([python, "-c", CHILD, json.dumps(STAGES), json.dumps(TIMED)], check=True,
                         capture_output=True, text=True, env=env)
    return json.loads(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", required=True, type=Path, help="the other checkout (with .venv)")
    ap.add_argument("--label", default=None, help="name of the other checkout in the table")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of the three processes")
    args = ap.parse_args()
    base = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    label = args.label or str(args.against)
    sides = {label: (str(args.against / ".venv" / "bin" / "python"), base),
             "this, numpy": (sys.executable, dict(base, TRAJSIG_SHORT_KERNEL="numpy")),
             "this, compiled": (sys.executable, dict(base, TRAJSIG_SHORT_KERNEL="compiled"))}
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in sides}
    load0 = os.getloadavg()[0]
    for r in range(args.rounds):
        for name in (list(sides) if r % 2 else list(sides)[::-1]):
            runs[name].append(_run(*sides[name]))
    load1 = os.getloadavg()[0]

    def cell(name: str, stage: str) -> str:
        vals = [run.get(stage, 0.0) for run in runs[name]]
        return f"{statistics.median(vals):.2f}"

    rows = [f"| {stage} | " + " | ".join(cell(name, stage) for name in sides) + " |"
            for stage in ("describe", *STAGES)]
    timed = [f"| {stage} | " + " | ".join(cell(name, stage) for name in sides) + " |"
             for stage in ("describe (timed)", *(label for _, _, label in TIMED))]
    lines = [
        "# describe() stages at 200 samples, processes alternating (issue 16)", "",
        f"`python bench/bench_describe_stages.py --against {args.against} --label {label} --rounds "
        f"{args.rounds}`: noisy helix, 200 samples; row `describe` the median CPU ms of 60 unprofiled "
        "calls, the stages cProfile's cumulative ms per call over 100 profiled calls (its overhead "
        "included, alike on every side); median over the processes. Machine load average at start / "
        f"end: {load0:.1f} / {load1:.1f} on {os.cpu_count()} cores (shared).", "",
        "| stage | " + " | ".join(sides) + " |", "| --- |" + " ---: |" * len(sides),
        *rows, "",
        "Unprofiled, per stage: the median CPU ms per call over 60 calls of each stage, timed by a "
        "wrapper in the module that calls it (`·` a part of the stage above; the window choice's "
        "parts are its own calls of them); `describe (timed)` the whole call with the wrappers; "
        "median over the processes.", "",
        "| stage | " + " | ".join(sides) + " |", "| --- |" + " ---: |" * len(sides),
        *timed,
    ]
    atomic_write_text(Path(__file__).parent / "results" / "describe_stages.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
