"""DTW speed: our numba kernels against dtaidistance's C implementation, and k-NN search.

Writes ``bench/results/dtw.md``. Run: ``python bench/bench_dtw.py [--quick]``.

Inputs are random-walk (N, 4) float64 sequences (signature-feature-like: smooth, correlated).
Times are CPU time of this process (``time.process_time``), the minimum over repeats: the
machine is shared, and CPU time is far less disturbed by other jobs than wall time.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trajsig.signature.matching import dtw_engine  # noqa: E402
from trajsig.signature.matching.dtw import dtw, dtw_distance  # noqa: E402
from trajsig.signature.matching.dtw_search import build_templates, knn  # noqa: E402


def walk(rng: np.random.Generator, n: int, c: int = 4) -> np.ndarray:
    return np.cumsum(rng.normal(size=(n, c)), axis=0) / np.sqrt(n)


def best_time(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return min(ts)


def paired(ref, fn, pairs: int) -> tuple[float, float, float]:
    """Interleaved timing of ``ref`` and ``fn``: (min ref, min fn, median of per-pair ratios).

    Alternating the two within each pair makes the ratio robust to the load of a shared machine.
    """
    ref()
    fn()
    tr, tf, ratios = [], [], []
    for _ in range(pairs):
        t0 = time.process_time()
        ref()
        t1 = time.process_time()
        fn()
        t2 = time.process_time()
        tr.append(t1 - t0)
        tf.append(t2 - t1)
        ratios.append((t2 - t1) / (t1 - t0))
    return min(tr), min(tf), float(np.median(ratios))


def first_call(cache_dir: str, n: int, mode: str) -> tuple[float, float, float, bool]:
    """(import wall s, first-call wall s, process CPU s, numba imported?) of import + a first
    ``dtw`` of two n × 4 random walks in a fresh interpreter whose numba cache is ``cache_dir``
    (``NUMBA_CACHE_DIR``) and whose engine mode is ``mode`` (``TRAJSIG_DTW_KERNEL``)."""
    code = ("import sys, time; t0=time.perf_counter(); import numpy as np; "
            "from trajsig.signature.matching.dtw import dtw; t1=time.perf_counter(); "
            f"r=np.random.default_rng(0); a=r.normal(size=({n},4)).cumsum(0); "
            f"b=r.normal(size=({n},4)).cumsum(0); t2=time.perf_counter(); dtw(a, b); "
            "t3=time.perf_counter(); print(t1-t0, t3-t2, time.process_time(), 'numba' in sys.modules)")
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "TRAJSIG_DTW_KERNEL": mode}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         check=True, env=env)
    a, b, c, d = out.stdout.split()
    return float(a), float(b), float(c), d == "True"


def first_call_lines() -> list[str]:
    """The results' first-call table: the default engine from an empty cache at three sizes,
    then the compiled kernel forced, compiling into an empty cache and loading from it."""
    import tempfile

    lines = ["| engine | numba cache | sequences | import (s) | first call (s) | process CPU (s) | "
             "numba imported |", "| --- | --- | --- | ---: | ---: | ---: | --- |"]
    runs = []
    for n in (5, 300, 1000):
        with tempfile.TemporaryDirectory() as cache:
            runs.append(("auto (default)", "empty", n, first_call(cache, n, "auto")))
    with tempfile.TemporaryDirectory() as cache:
        runs.append(("compiled", "empty (compiles)", 300, first_call(cache, 300, "compiled")))
        runs.append(("compiled", "warm (loads)", 300, first_call(cache, 300, "compiled")))
    for engine, cache, n, (t_imp, t_first, cpu, nb) in runs:
        lines.append(f"| {engine} | {cache} | {n} × {n} × 4 | {t_imp:.2f} | {t_first:.3f} | "
                     f"{cpu:.2f} | {'yes' if nb else 'no'} |")
    worst = max(r[3][1] for r in runs if r[0].startswith("auto"))
    lines += ["", f"Target (issue 16: first call ≤ 1 s, from an empty cache): the default engine's "
              f"slowest first call above {worst:.3f} s — {'met' if worst <= 1 else 'NOT met'} "
              "(the import of numpy and the package is listed apart)."]
    return lines


def numba_floor() -> float:
    """Wall s of the first call of a trivial cached numba function in a fresh interpreter (cache
    warm): numba's own one-off start-up (typing and target registries), paid by any kernel."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "triv.py"
        src.write_text("import numba\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\n")
        code = (f"import sys, time; sys.path.insert(0, {d!r}); import triv; t=time.perf_counter(); "
                "triv.f(1.0); print(time.perf_counter()-t)")
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    reps = 3 if args.quick else 7
    rng = np.random.default_rng(0)
    dtw_engine.set_mode("compiled")  # the timed rows: the compiled kernel (wavefront rows below)
    load_start = os.getloadavg()[0]
    from dtaidistance import __version__ as dtai_version
    from dtaidistance import dtw_ndim

    a, b = walk(rng, 1000), walk(rng, 1000)
    pairs = 7 if args.quick else 21
    ref_val = dtw_ndim.distance_fast(a, b)
    ours_val = float(np.sqrt(dtw_distance(a, b, step="symmetric1", metric="sqeuclidean")))

    def ref():
        return dtw_ndim.distance_fast(a, b)

    def ref_w():
        return dtw_ndim.distance_fast(a, b, window=100)

    an = a.copy()
    an[::7, 2:] = np.nan
    cases = [
        ("`dtw_distance` symmetric1, sqeuclidean (same quantity)", ref,
         lambda: dtw_distance(a, b, step="symmetric1", metric="sqeuclidean")),
        ("`dtw_distance` symmetric1, l2", ref, lambda: dtw_distance(a, b, step="symmetric1")),
        ("`dtw_distance` symmetric2, l2 (default)", ref, lambda: dtw_distance(a, b)),
        ("`dtw_distance` symmetric2, l1", ref, lambda: dtw_distance(a, b, metric="l1")),
        ("`dtw_distance` symmetric2, l2, 1/7 of samples with NaN τ channels", ref,
         lambda: dtw_distance(an, b)),
        ("`dtw` with path (symmetric2, l2)", ref, lambda: dtw(a, b)),
        ("`dtw` no path, with path length (symmetric2, l2)", ref, lambda: dtw(a, b, return_path=False)),
        ("`dtw_distance` symmetric1 sqeuclidean, window=100 (vs dtaidistance window=100)", ref_w,
         lambda: dtw_distance(a, b, step="symmetric1", metric="sqeuclidean", window=100)),
        ("`dtw_distance` symmetric2 l2, window=100 (vs dtaidistance window=100)", ref_w,
         lambda: dtw_distance(a, b, window=100)),
    ]
    c, d = walk(rng, 300), walk(rng, 300)
    cases += [
        ("`dtw_distance` symmetric2, l2 (default), 300 × 300", lambda: dtw_ndim.distance_fast(c, d),
         lambda: dtw_distance(c, d)),
        ("`dtw` with path (default) vs dtaidistance `warping_path(use_c=True)`, 1000 × 1000",
         lambda: dtw_ndim.warping_path(a, b, use_c=True), lambda: dtw(a, b)),
        ("`dtw` with path (default) vs dtaidistance `warping_path(use_c=True)`, 300 × 300",
         lambda: dtw_ndim.warping_path(c, d, use_c=True), lambda: dtw(c, d)),
        ("`dtw` with path vs our own `dtw_distance` (path overhead), 1000 × 1000",
         lambda: dtw_distance(a, b), lambda: dtw(a, b)),
    ]

    def wavefront(f):
        def run():
            with dtw_engine.using("numpy"):
                return f()
        return run

    cases += [
        ("NumPy wavefront (first calls): `dtw_distance` default, 300 × 300",
         lambda: dtw_ndim.distance_fast(c, d), wavefront(lambda: dtw_distance(c, d))),
        ("NumPy wavefront: `dtw` with path vs `warping_path(use_c=True)`, 300 × 300",
         lambda: dtw_ndim.warping_path(c, d, use_c=True), wavefront(lambda: dtw(c, d))),
        ("NumPy wavefront: `dtw_distance` default, 1000 × 1000", ref, wavefront(lambda: dtw_distance(a, b))),
        ("NumPy wavefront: `dtw` with path vs `warping_path(use_c=True)`, 1000 × 1000",
         lambda: dtw_ndim.warping_path(a, b, use_c=True), wavefront(lambda: dtw(a, b))),
    ]
    rows = [(name, *paired(r, f, pairs)) for name, r, f in cases]

    # k-NN search
    search_rows = []
    for length, label in (((40, 90), "40–90 samples (Auslan/MSR-like)"), ((150, 300), "150–300 samples")):
        temps = [walk(rng, int(rng.integers(*length))) for _ in range(1000)]
        ts = build_templates(temps)
        queries = [temps[int(k)] + rng.normal(scale=0.05, size=(1, 4)) for k in rng.integers(0, 1000, 5)]
        queries += [walk(rng, int(rng.integers(*length))) for _ in range(5)]
        for window in (None, "10%"):
            def win(q, window=window):
                return None if window is None else max(1, round(0.1 * len(q)))
            for bounds in ("auto", "envelope", "endpoints", "none"):
                times = []
                stats = np.zeros(3)
                for q in queries:
                    times.append(best_time(lambda q=q, ts=ts, bounds=bounds: knn(
                        q, ts, 1, window=win(q), bounds=bounds), max(1, reps // 3)))
                    r = knn(q, ts, 1, window=win(q), bounds=bounds)
                    stats += [r.n_lb_pruned, r.n_abandoned, r.n_full]
                search_rows.append((label, window or "none", bounds,
                                    float(np.median(times)), float(np.max(times)), stats / len(queries)))

    first_lines = first_call_lines()
    floor = numba_floor()
    out = [
        "# DTW benchmark",
        "",
        f"`python bench/bench_dtw.py{' --quick' if args.quick else ''}` — "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, dtaidistance {dtai_version}, load average {load_start:.1f} at the "
        f"start and {os.getloadavg()[0]:.1f} at the end (2 cores). Times are CPU time of this process "
        "(`time.process_time`): the 2-core machine was shared with other jobs, which disturbs wall "
        f"time far more. Search times are the best of {max(1, reps // 3)} runs per query.",
        "",
        "## 1000 × 1000, 4 channels",
        "",
        f"{pairs} interleaved pairs (dtaidistance, ours) per row; the ratio is the median of the "
        "per-pair ratios, the times are the minima.",
        "",
        "| implementation | dtaidistance (ms) | ours (ms) | ratio |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, tr, tf, ratio in rows:
        out.append(f"| {name} | {tr * 1e3:.2f} | {tf * 1e3:.2f} | {ratio:.2f} |")
    r_def = rows[2][3]
    out += [
        "",
        f"Same quantity: dtaidistance {ref_val:.10f}, ours {ours_val:.10f} "
        f"(relative difference {abs(ours_val - ref_val) / ref_val:.1e}). dtaidistance is "
        "`dtw_ndim.distance_fast` (C; sqrt of the summed squared L2 along a symmetric1 path).",
        f"Ratio = our time / dtaidistance's (< 1: ours faster). Issue 16 targets: default distance "
        f"no slower than dtaidistance on 1000² ({r_def:.2f}: {'met' if r_def <= 1 else 'NOT met'}) and "
        f"300² ({rows[9][3]:.2f}: {'met' if rows[9][3] <= 1 else 'NOT met'}); distance + path no slower "
        f"than dtaidistance's C warping_path ({rows[10][3]:.2f}, {rows[11][3]:.2f}: "
        f"{'met' if max(rows[10][3], rows[11][3]) <= 1 else 'NOT met'}) and ≤ 1.5× our distance-only "
        f"time ({rows[12][3]:.2f}: {'met' if rows[12][3] <= 1.5 else 'NOT met'}).",
        "The window rows compare with dtaidistance's own window=100 (its band is |i − j| < 100 on "
        "equal lengths; ours is |j − i(Q−1)/(P−1)| ≤ 100, one cell wider).",
        "",
        "Import and first `dtw` call in a fresh interpreter (wall s; CPU s of the whole process). "
        "The default engine (`signature/matching/dtw_engine.py`) runs the NumPy wavefront until the "
        "compiled kernel pays for itself; the bench's timed rows force the compiled kernel.",
        "",
        *first_lines,
        "",
        f"First call of a trivial cached numba function in a fresh interpreter: {floor:.2f} s — numba's "
        "own one-off start-up (it loads its typing and target registries, importing scipy.linalg for "
        "BLAS), paid by any numba kernel.",
        "",
        "## 1-NN search over 1000 templates (symmetric2, l2, rank by ū)",
        "",
        "Ten queries per row: five noisy copies of a template, five unrelated random walks. "
        "Window 10 % = Sakoe–Chiba half-width of 10 % of the query length.",
        "",
        "| templates | window | `bounds=` | median (ms) | max (ms) | pruned by LB | abandoned | full DTW |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, window, lb, med, mx, st in search_rows:
        out.append(f"| {label} | {window} | {lb} | {med * 1e3:.1f} | {mx * 1e3:.1f} | {st[0]:.0f} | "
                   f"{st[1]:.0f} | {st[2]:.0f} |")
    worst = max(r[4] for r in search_rows if r[2] == "auto")
    med10 = max(r[3] for r in search_rows if r[2] == "auto" and r[1] == "10%" and r[0].startswith("40"))
    out += ["", f"Target (issue 16: 1-NN over 1000 templates ≤ 20 ms per query; Auslan/MSR-like lengths, "
            f"10 % band, `bounds=\"auto\"`): median {med10 * 1e3:.1f} ms — "
            f"{'met' if med10 <= 0.02 else 'NOT met'}. "
            f"Worst query of any `auto` row {worst * 1e3:.0f} ms. `none` is the plain DTW scan with "
            "early abandoning (templates in stored order), for reference.", "",
            "Classification of the real Auslan recordings (≈ 3,200 templates and queries): "
            "`bench/results/classify_speed.md` (`python bench/bench_classify_speed.py`).", ""]
    dest = ROOT / "bench" / "results" / "dtw.md"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text("\n".join(out), encoding="utf-8")
    print("\n".join(out))


if __name__ == "__main__":
    main()
