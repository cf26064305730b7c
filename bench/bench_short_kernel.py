"""Benchmark: describe()'s compiled short-curve kernels (the window choice's measured edge table
and interior measurement; the fits pass, short_pass.py) against numpy, and the rule that picks
between them (issue 16; signature/estimation/short_path.py, window_edge_kernel.py,
window_interior_kernel.py, short_kernel.py).

1. In one process, calls alternating: describe(), its window choice alone (``choose_windows``)
   and its fits pass alone (``short_pass.fits_and_invariants``: the fits, invariants and edge
   refit, served up to ``short_pass.MAX_SAMPLES``) on numpy and with the compiled kernels, on the
   noisy scaled helix of bench_describe_speed.py at 30, 50, 100, 200 and 1000 samples (median
   CPU; values checked identical), and the minor page faults per describe() call.
2. The kernels' price in fresh processes that have imported numpy and trajsig and described once:
   numba's import, then the cached load (the first compiled window choice minus a numpy one),
   and the compile from an empty cache (``NUMBA_CACHE_DIR`` a new temporary folder).
3. The ski-rental rule in a fresh process: ``--calls`` describe() calls of 200 samples under
   ``auto`` (the call at which it switched, total wall) against ``numpy`` only.
5. The rounding estimate behind the compiled interior measurement's fallback
   (``window_interior.rounding_could_flip``): |numpy − compiled| of every squared difference,
   both passes, in units of eps·|x|·(the candidate's basis-derivative weights), on test curves
   and Auslan signs (``--rounding`` only: just this part, printed).
4. The same on real data, as ``trajsig learn`` describes it: every Auslan recording of the shared
   data (UCI "Australian Sign Language signs", Kadous; PowerGlove, 95 signs) described once in
   one fresh process, ``auto`` against ``numpy``, processes alternating (``--auslan-rounds``).
Writes bench/results/short_kernel.md. Run: python bench/bench_short_kernel.py [--calls 1500]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from trajsig.signature import curves
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.estimation import describe as D
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.window_interior import ROUNDING_FACTOR as WI_FACTOR
from trajsig.signature.trajectory import Trajectory

SIZES = (30, 50, 100, 200, 1000)
FIELDS = ("kappa", "kappa_s", "tau", "tau_s", "kappa_se", "kappa_s_se", "tau_se", "tau_s_se")


def helix(n: int) -> Trajectory:
    """bench_describe_speed's noisy scaled helix of ``n`` samples."""
    k = n / 200
    c = curves.helix(n=n, turns=1.5 * k, duration=6.0 * k, beta=0.0)
    sigma = 5e-4 * extent(curves.helix(n=200, beta=0.0).xyz)
    return Trajectory(c.t, c.xyz + np.random.default_rng(1).normal(0.0, sigma, c.xyz.shape))


def _cpu(f, *args) -> float:
    c0 = time.process_time()
    f(*args)
    return time.process_time() - c0


def in_process(calls: int) -> list[str]:
    """Rows of part 1: describe() and its window choice alone, numpy against compiled, alternating."""
    rows = []
    choose = D.choose_windows
    fits = D.short_pass.fits_and_invariants
    spent = [0.0, 0.0]

    def timed_choice(*a, **k):
        c0 = time.process_time()
        out = choose(*a, **k)
        spent[0] += time.process_time() - c0
        return out

    def timed_fits(*a, **k):
        c0 = time.process_time()
        out = fits(*a, **k)
        spent[1] += time.process_time() - c0
        return out

    D.choose_windows = timed_choice  # describe reads the module attribute
    D.short_pass.fits_and_invariants = timed_fits
    try:
        for n in SIZES:
            tr = helix(n)
            res = {}
            for mode in ("numpy", "compiled"):
                with short_path.using(mode):
                    res[mode] = describe(tr)
            same = all(np.array_equal(getattr(res["numpy"], f), getattr(res["compiled"], f), equal_nan=True)
                       for f in FIELDS) and res["numpy"].params == res["compiled"].params
            t = {"numpy": [], "compiled": []}
            e = {"numpy": [], "compiled": []}
            p = {"numpy": [], "compiled": []}
            faults = {"numpy": 0, "compiled": 0}
            for i in range(calls if n < 1000 else calls // 3):
                for mode in (("numpy", "compiled") if i % 2 else ("compiled", "numpy")):
                    with short_path.using(mode):
                        spent[:] = [0.0, 0.0]
                        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
                        t[mode].append(_cpu(describe, tr))
                        faults[mode] += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
                        e[mode].append(spent[0])
                        p[mode].append(spent[1])
            med = {k: statistics.median(v) * 1e3 for k, v in t.items()}
            emed = {k: statistics.median(v) * 1e3 for k, v in e.items()}
            pmed = {k: statistics.median(v) * 1e3 for k, v in p.items()}
            flt = {k: v / len(t[k]) for k, v in faults.items()}
            saved = med["numpy"] - med["compiled"]
            rows.append(f"| {n} | {med['numpy']:.2f} | {med['compiled']:.2f} | {saved:.2f} | "
                        f"{emed['numpy']:.2f} | {emed['compiled']:.2f} | "
                        f"{1 - emed['compiled'] / emed['numpy']:.2f} | "
                        f"{pmed['numpy']:.2f} | {pmed['compiled']:.2f} | "
                        f"{1 - pmed['compiled'] / pmed['numpy']:.2f} | "
                        f"{flt['numpy']:.0f} → {flt['compiled']:.0f} | "
                        f"{'yes' if same else 'NO'} |")
    finally:
        D.choose_windows = choose
        D.short_pass.fits_and_invariants = fits
    return rows


PRICE = """
import time, json
import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation import delta_method, se_grid, short_pass, short_path
from trajsig.signature.estimation.describe import describe
from trajsig.signature.trajectory import Trajectory
c = curves.helix(n=60)
tr = Trajectory(c.t, c.xyz + np.random.default_rng(0).normal(0.0, 1e-3, c.xyz.shape))
delta_method.ENABLED = se_grid.ENABLED = False  # their loops follow their own rule in auto
short_path.set_mode("numpy")
describe(tr)  # the process as describe() leaves it: numpy and trajsig imported, warm
numpy_s = []
for _ in range(3):
    w0, c0 = time.perf_counter(), time.process_time()
    describe(tr)
    numpy_s.append((time.perf_counter() - w0, time.process_time() - c0))
w0, c0 = time.perf_counter(), time.process_time()
import numba
w1, c1 = time.perf_counter(), time.process_time()
short_path.set_mode("compiled")
describe(tr)  # loads (or compiles) every short kernel: the window choice's and the fits pass's
w2, c2 = time.perf_counter(), time.process_time()
assert all(k.is_compiled for k in short_pass.ALL_KERNELS)
nw, nc = min(numpy_s)
print(json.dumps([w1 - w0, c1 - c0, w2 - w1 - nw, c2 - c1 - nc]))
"""


def price(env: dict[str, str]) -> list[float]:
    """[numba import wall s, its CPU s, the kernels' load (or compile) wall s, its CPU s] of a
    fresh process that has imported numpy and trajsig and described once already (what a
    describe() call that switches to the kernels pays: the first compiled describe()'s time minus
    a numpy one's; the standard errors' loops off on both sides, as auto leaves them on short
    calls)."""
    out = subprocess.run([sys.executable, "-c", PRICE], check=True, capture_output=True, text=True, env=env)
    return json.loads(out.stdout)


RULE = """
import sys, time, json
sys.path.insert(0, %r)
from bench_short_kernel import helix
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation import window_edge_kernel as K
from trajsig.signature.estimation.describe import describe
short_path.set_mode(sys.argv[1])
tr = helix(200)
w0, c0, switched = time.perf_counter(), time.process_time(), None
for i in range(int(sys.argv[2])):
    describe(tr)
    if switched is None and K.edge_sq_kernel.is_compiled:
        switched = i
print(json.dumps([time.perf_counter() - w0, time.process_time() - c0, switched]))
"""


def rule(mode: str, calls: int) -> list[float]:
    """[wall s, CPU s, call index at which the kernel was compiled or None] of a fresh process."""
    code = RULE % str(Path(__file__).parent)
    out = subprocess.run([sys.executable, "-c", code, mode, str(calls)], check=True, capture_output=True,
                         text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    return json.loads(out.stdout)


AUSLAN = """
import sys, time, json
from pathlib import Path
from trajsig.importers import read_auslan_sign
from trajsig.signature.estimation import short_path
from trajsig.signature.estimation import window_edge_kernel as K
from trajsig.signature.estimation.describe import describe
short_path.set_mode(sys.argv[1])
trs = []
for f in sorted(Path(sys.argv[2]).glob("*/*.sign")):
    try:
        tr = read_auslan_sign(f)
    except ValueError:
        continue
    if len(tr) >= 7:
        trs.append(tr)
w0, c0, switched, done = time.perf_counter(), time.process_time(), None, 0
for i, tr in enumerate(trs):
    try:
        describe(tr)
        done += 1
    except ValueError:
        pass
    if switched is None and K.edge_sq_kernel.is_compiled:
        switched = i
print(json.dumps([time.perf_counter() - w0, time.process_time() - c0, switched, done]))
"""
AUSLAN_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "trajectories" / "auslan_powerglove"


def auslan(mode: str) -> list[float]:
    """[wall s, CPU s, recording index at which the kernels were compiled or None, recordings
    described] of describing every Auslan recording once in a fresh process."""
    out = subprocess.run([sys.executable, "-c", AUSLAN, mode, str(AUSLAN_DIR)], check=True,
                         capture_output=True, text=True, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    return json.loads(out.stdout)


def rounding_rows() -> list[str]:
    """Rows of part 5: the measured numpy − compiled differences of the interior statistics in
    the units of ``window_interior.ROUNDING_FACTOR`` (per pass: the largest over its elements)."""
    from trajsig.signature.estimation import window_choice as W
    from trajsig.signature.estimation import window_interior as WI
    from trajsig.signature.estimation.ortho import windows

    def passes(t: np.ndarray, xyz: np.ndarray) -> list[float]:
        n = len(t)
        x = xyz - xyz[0]
        cands = W._candidates(n, (4, 5, 6, 7, 8), None)
        cen = W._centres(n, cands, 500)
        tab = WI._interior_tables(cands)
        big = max(int(tab["mr"].max()), *(m for m, _ in cands))
        win = windows(x, cen, big)
        amp, dt = float(np.max(np.abs(x))), float(t[1] - t[0])
        bn = np.random.default_rng(2).normal(size=(cen.size, 3))
        bn /= np.linalg.norm(bn, axis=1, keepdims=True)
        ca: dict = {}
        cb: dict = {}
        out = []
        for b in (None, bn):
            a = WI._interior_sq(x, cen, tab, dt, b, win, ca)
            k = WI._interior_sq(x, cen, tab, dt, b, win, cb, compiled=True)
            d = tab["rounding"] / WI.ROUNDING_FACTOR * (dt ** -np.arange(5.0) * amp)  # one unit
            with np.errstate(divide="ignore", invalid="ignore"):
                out.append(float(np.nanmax(np.abs(a - k) / (2.0 * np.sqrt(a) * d + d * d))))
        return out

    groups: dict[str, list[float]] = {"test curves, noise-free": [], "test curves, noisy (1e-4, 1e-3)": [],
                                      "Auslan signs": []}
    for name in ("helix", "trefoil", "viviani", "brief_curve", "conical_helix"):
        for n in (30, 60, 100, 200, 1000):
            for noise in (0.0, 1e-4, 1e-3):
                c = getattr(curves, name)(n=n)
                x = c.xyz + np.random.default_rng(1).normal(0.0, noise * extent(c.xyz), c.xyz.shape)
                key = "test curves, noisy (1e-4, 1e-3)" if noise else "test curves, noise-free"
                groups[key] += passes(c.t, x)
    if AUSLAN_DIR.is_dir():
        from trajsig.importers import read_auslan_sign

        for f in sorted(AUSLAN_DIR.glob("*/*.sign"))[::37]:
            try:
                tr = read_auslan_sign(f)
            except ValueError:
                continue
            if len(tr) >= 30 and tr.n_valid == len(tr):
                groups["Auslan signs"] += passes(tr.t, tr.xyz)
    return [f"| {g} | {len(v)} | {np.median(v):.2f} | {np.percentile(v, 90):.2f} | {max(v):.2f} |"
            for g, v in groups.items() if v]


ROUNDING_HEAD = ["| inputs | passes | median | 90th percentile | largest |",
                 "| --- | ---: | ---: | ---: | ---: |"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=1500, help="describe() calls of part 3")
    ap.add_argument("--pairs", type=int, default=60, help="alternating pairs of part 1")
    ap.add_argument("--auslan-rounds", type=int, default=2, help="process pairs of part 4 (0: skip)")
    ap.add_argument("--rounding", action="store_true", help="only part 5, printed (no results file)")
    args = ap.parse_args()
    if args.rounding:
        print("\n".join(ROUNDING_HEAD + rounding_rows()))
        return
    load0 = os.getloadavg()[0]
    rows = in_process(args.pairs)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    warm = [price(env) for _ in range(5)]
    with tempfile.TemporaryDirectory() as tmp:
        cold = price(dict(env, NUMBA_CACHE_DIR=tmp))
    runs = {mode: rule(mode, args.calls) for mode in ("auto", "numpy")}
    rounding = rounding_rows()
    signs: dict[str, list[list[float]]] = {"auto": [], "numpy": []}
    for r in range(args.auslan_rounds if AUSLAN_DIR.is_dir() else 0):
        for mode in (("auto", "numpy") if r % 2 else ("numpy", "auto")):
            signs[mode].append(auslan(mode))
    load1 = os.getloadavg()[0]
    lines = [
        "# describe(): compiled short-curve window choice against numpy (issue 16)", "",
        f"`python bench/bench_short_kernel.py --calls {args.calls} --pairs {args.pairs}`; machine load "
        f"average at start / end {load0:.1f} / {load1:.1f} on {os.cpu_count()} cores (shared).", "",
        "## 1. In one process, calls alternating (median CPU ms per call)", "",
        "| N | describe() numpy | describe() compiled | saved | window choice numpy | "
        "window choice compiled | share saved | fits pass numpy | fits pass compiled | share saved | "
        "minor faults per call | values identical |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        *rows, "",
        "## 2. Price of the compiled kernels (fresh processes, wall s)", "",
        "Each a fresh process that has already imported numpy and trajsig and described once (as a "
        "process that switches has): numba's import, then the kernels' load from numba's cache (or "
        "their compile; the window choice's and the fits pass's, short_pass.ALL_KERNELS) = the first "
        "compiled describe() minus a numpy one.", "",
        "| | numba import wall | numba import CPU | kernels load wall | kernels load CPU |",
        "| --- | ---: | ---: | ---: | ---: |",
        *(f"| warm cache, run {i + 1} | {a:.3f} | {b:.3f} | {c:.3f} | {d:.3f} |"
          for i, (a, b, c, d) in enumerate(warm)),
        f"| empty cache (compile) | {cold[0]:.3f} | {cold[1]:.3f} | {cold[2]:.3f} | {cold[3]:.3f} |", "",
        f"## 3. The rule: {args.calls} describe() calls of 200 samples in a fresh process", "",
        "| mode | wall s | CPU s | compiled at call |", "| --- | ---: | ---: | ---: |",
        *(f"| {m} | {w:.2f} | {c:.2f} | {'–' if s is None else s} |" for m, (w, c, s) in runs.items()),
    ]
    lines += ["", "## 5. numpy − compiled interior statistics, in units of eps·|x|·(basis weights)", "",
              f"`window_interior.ROUNDING_FACTOR` = {WI_FACTOR} of these units is the rounding estimate; the "
              "largest measured difference per pass (first pass and binormal pass):", "",
              *ROUNDING_HEAD, *rounding]
    if signs["auto"]:
        lines += ["", f"## 4. Every Auslan recording described once in a fresh process ({args.auslan_rounds} "
                  "process pairs, alternating)", "",
                  "| mode | recordings | wall s | CPU s | compiled at recording |",
                  "| --- | ---: | ---: | ---: | ---: |",
                  *(f"| {m} | {n} | {w:.2f} | {c:.2f} | {'–' if s is None else s} |"
                    for m, rs in signs.items() for (w, c, s, n) in rs)]
    atomic_write_text(Path(__file__).parent / "results" / "short_kernel.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
