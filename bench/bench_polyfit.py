"""Benchmark: polyfit signature estimation throughput and memory (target ≥ 2 M samples/s, one core).

Measures, on a long smooth curve with noise:
  - ``fit+invariants``: local fits of all derivative orders + the §2 formulas (fixed windows);
  - ``describe (fixed window)``: the full public entry point with an explicit window;
  - ``describe (auto window)``: the default, including noise estimation and window choice;
  - the non-uniform-timestamp path (batched normal equations);
and the peak traced memory per sample (tracemalloc), at two sizes to show it is linear in N.
Writes bench/results/polyfit.md. Run: python bench/bench_polyfit.py
"""

from __future__ import annotations

import os
import platform
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

from signature.describe import describe
from signature.estimate_polyfit import fit_derivatives, invariants
from signature.trajectory import Trajectory


def curve(n: int, jitter: bool = False) -> Trajectory:
    t = np.arange(n) / 100.0
    if jitter:
        t = t + np.random.default_rng(1).uniform(-0.2, 0.2, n) / 100.0
        t[0], t[-1] = 0.0, (n - 1) / 100.0
    s = 0.3 * t
    x = np.column_stack([np.cos(s) * (1 + 0.2 * np.sin(0.7 * s)), np.sin(s),
                         0.1 * s + 0.05 * np.cos(1.3 * s)])
    x += np.random.default_rng(0).normal(0, 1e-4, x.shape)
    return Trajectory(t, x)


def best_of(fn, repeat: int = 3) -> tuple[float, float]:
    """Best wall-clock and best CPU (process) time in s; CPU time is what one core spends,
    robust to other processes sharing the machine."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def peak_mem(fn) -> int:
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main() -> None:
    rows = []
    n = 1_000_000
    tr = curve(n)
    tj = curve(200_000, jitter=True)
    cases = [
        ("fit+invariants, w=9, p=6", n, lambda: invariants(fit_derivatives(tr.t, tr.xyz, 4, 6))),
        ("fit+invariants, w=41, p=6", n, lambda: invariants(fit_derivatives(tr.t, tr.xyz, 20, 6))),
        ("describe, window=9 degree=6", n, lambda: describe(tr, window=9, degree=6)),
        ("describe, window=41 degree=6", n, lambda: describe(tr, window=41, degree=6)),
        ("describe, default (auto window)", n, lambda: describe(tr)),
        ("describe, window=9, non-uniform t", tj.t.size, lambda: describe(tj, window=9, degree=6)),
    ]
    for name, size, fn in cases:
        fn()  # warm-up (caches, page faults)
        wall, cpu = best_of(fn)
        rows.append((name, size, wall, cpu, size / cpu / 1e6))
        print(f"{name:40s} N={size:>9d} wall {wall:7.3f} s cpu {cpu:7.3f} s "
              f"{size / cpu / 1e6:6.2f} M samples/s (cpu)", flush=True)
    mem = []
    for size in (100_000, 400_000):
        t2 = curve(size)
        peak = peak_mem(lambda t2=t2: describe(t2, window=9, degree=6))
        mem.append((size, peak))
        print(f"peak memory N={size}: {peak / 1e6:.1f} MB ({peak / size:.0f} B/sample)", flush=True)
    lines = [
        "# polyfit signature estimation benchmark",
        "",
        f"`python bench/bench_polyfit.py` on {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, one thread "
        "(OMP/OPENBLAS/MKL_NUM_THREADS=1), best of 3 after a warm-up. "
        "Curve: smooth 3-D curve, 100 Hz, noise 1e-4.",
        "",
        "Target: ≥ 2 M samples/s on one core; memory linear in N.",
        "",
        f"Machine load average while measuring: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
        "(shared); throughput is computed from the process CPU time.",
        "",
        "| case | N | wall (s) | CPU (s) | M samples/s (CPU) |",
        "| --- | ---: | ---: | ---: | ---: |",
        *[f"| {a} | {b} | {c:.3f} | {d:.3f} | {e:.2f} |" for a, b, c, d, e in rows],
        "",
        "≥ 2 M samples/s (CPU) reached by: "
        + (", ".join(r[0] for r in rows if r[4] >= 2.0) or "none")
        + "; not reached by: " + (", ".join(r[0] for r in rows if r[4] < 2.0) or "none") + ".",
        "",
        "| N | peak traced memory (MB) | bytes / sample |",
        "| ---: | ---: | ---: |",
        *[f"| {s} | {p / 1e6:.1f} | {p / s:.0f} |" for s, p in mem],
        "",
    ]
    out = Path(__file__).resolve().parent / "results" / "polyfit.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
