"""DTW speed: our numba kernels against dtaidistance's C implementation, and k-NN search.

Writes ``bench/results/dtw.md``. Run: ``python bench/bench_dtw.py [--quick]``.

Inputs are random-walk (N, 4) float64 sequences (signature-feature-like: smooth, correlated).
Times are the minimum over repeats (the machine is shared; the minimum is the least disturbed).
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from signature.dtw import dtw, dtw_distance  # noqa: E402
from signature.dtw_search import build_templates, knn  # noqa: E402


def walk(rng: np.random.Generator, n: int, c: int = 4) -> np.ndarray:
    return np.cumsum(rng.normal(size=(n, c)), axis=0) / np.sqrt(n)


def best_time(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def first_call_seconds() -> float:
    """Import + first DTW call in a fresh interpreter (numba cache warm after the first run)."""
    code = ("import time; t=time.perf_counter(); import numpy as np; from signature.dtw import dtw; "
            "dtw(np.ones((5,4)), np.zeros((6,4))); print(time.perf_counter()-t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    reps = 3 if args.quick else 7
    rng = np.random.default_rng(0)
    from dtaidistance import __version__ as dtai_version
    from dtaidistance import dtw_ndim

    a, b = walk(rng, 1000), walk(rng, 1000)
    rows = []
    t_ref = best_time(lambda: dtw_ndim.distance_fast(a, b), reps)
    ref_val = dtw_ndim.distance_fast(a, b)
    ours_val = float(np.sqrt(dtw_distance(a, b, step="symmetric1", metric="sqeuclidean")))
    rows.append(("dtaidistance `dtw_ndim.distance_fast` (C; sqrt of summed squared L2, symmetric1)", t_ref))
    cases = [
        ("`dtw_distance` symmetric1, sqeuclidean (same quantity)",
         dict(step="symmetric1", metric="sqeuclidean")),
        ("`dtw_distance` symmetric1, l2", dict(step="symmetric1", metric="l2")),
        ("`dtw_distance` symmetric2, l2 (default)", dict(step="symmetric2", metric="l2")),
        ("`dtw_distance` symmetric2, l1", dict(step="symmetric2", metric="l1")),
    ]
    for name, kw in cases:
        rows.append((name, best_time(lambda kw=kw: dtw_distance(a, b, **kw), reps)))
    an = a.copy()
    an[::7, 2:] = np.nan
    rows.append(("`dtw_distance` symmetric2, l2, 1/7 of samples with NaN τ channels",
                 best_time(lambda: dtw_distance(an, b), reps)))
    rows.append(("`dtw` with path (symmetric2, l2)", best_time(lambda: dtw(a, b), reps)))
    rows.append(("`dtw` no path, with path length (symmetric2, l2)",
                 best_time(lambda: dtw(a, b, return_path=False), reps)))
    t_ref_w = best_time(lambda: dtw_ndim.distance_fast(a, b, window=100), reps)
    rows.append(("dtaidistance `distance_fast`, window=100", t_ref_w))
    rows.append(("`dtw_distance` symmetric1 sqeuclidean, window=100",
                 best_time(lambda: dtw_distance(a, b, step="symmetric1", metric="sqeuclidean", window=100),
                           reps)))
    rows.append(("`dtw_distance` symmetric2 l2, window=100",
                 best_time(lambda: dtw_distance(a, b, window=100), reps)))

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

    first = first_call_seconds()
    ratio = rows[1][1] / t_ref
    ratio_l2 = rows[3][1] / t_ref
    out = [
        "# DTW benchmark",
        "",
        f"`python bench/bench_dtw.py{' --quick' if args.quick else ''}` — "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, dtaidistance {dtai_version}. Minimum of {reps} runs; the 2-core machine "
        "was shared with other jobs, so absolute times are noisy.",
        "",
        "## 1000 × 1000, 4 channels, distance only",
        "",
        "| implementation | time (ms) | × dtaidistance |",
        "| --- | ---: | ---: |",
    ]
    for name, t in rows:
        base = t_ref_w if "window=100" in name else t_ref
        out.append(f"| {name} | {t * 1e3:.2f} | {t / base:.2f} |")
    out += [
        "",
        f"Same quantity: dtaidistance {ref_val:.10f}, ours {ours_val:.10f} "
        f"(relative difference {abs(ours_val - ref_val) / ref_val:.1e}).",
        f"Target (≤ 2× dtaidistance): symmetric1/sqeuclidean {ratio:.2f}×, default symmetric2/l2 "
        f"{ratio_l2:.2f}× — {'met' if max(ratio, ratio_l2) <= 2 else 'NOT met'}.",
        "The `window=100` rows are relative to dtaidistance with the same window (its band is |i − j| "
        "< 100 on equal lengths; ours is |j − i(Q−1)/(P−1)| ≤ 100, one cell wider).",
        "",
        f"Import + first call in a fresh interpreter (numba on-disk cache warm): {first:.2f} s.",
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
    out += ["", f"Target (1000 templates < 1 s per query) with the default `bounds=\"auto\"`: worst query "
            f"{worst * 1e3:.0f} ms — {'met' if worst < 1 else 'NOT met'}. `none` is the plain DTW scan with "
            "early abandoning (templates in stored order), for reference.", ""]
    dest = ROOT / "bench" / "results" / "dtw.md"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text("\n".join(out), encoding="utf-8")
    print("\n".join(out))


if __name__ == "__main__":
    main()
