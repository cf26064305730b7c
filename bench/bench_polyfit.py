"""Benchmark: polyfit signature estimation throughput and memory (target ≥ 2 M samples/s, one core).

Measures, on a long smooth curve with noise:
  - ``fit+invariants``: local fits of all derivative orders + the §2 formulas (fixed windows);
  - ``describe (fixed window)``: the full public entry point with an explicit window;
  - ``describe (auto window)``: the default, including noise estimation and window choice;
  - the non-uniform-timestamp path (±20 % jittered times, window 9: each window's orthonormal
    polynomials, compiled above ``local_fit_kernels.MIN_WORK``);
and the peak traced memory per sample (tracemalloc), at two sizes to show it is linear in N.
Writes bench/results/polyfit.md. Run: python bench/bench_polyfit.py (``--accuracy-only``: only the
accuracy table, which does not need an idle machine; ``--nonuniform-only``: only the non-uniform
throughput row, replaced in the file with a note of the run).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent, noise_sigma
from trajsig.signature.estimation.polyfit import fit_derivatives, invariants
from trajsig.signature.trajectory import Trajectory


def _fs_made_up(n: int = 150) -> curves.CurveTruth:
    """Not in signature.curves: κ = 0.9 + 0.4 cos 0.6s, τ = −0.3 + 0.25 sin 0.9s (as in the tests)."""
    return curves.frenet_serret_curve(
        lambda s: (0.9 + 0.4 * np.cos(0.6 * s), -0.24 * np.sin(0.6 * s)),
        lambda s: (-0.3 + 0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)), length=11.0, n=n, beta=0.6)


def _fs_sign_changing(n: int = 150) -> curves.CurveTruth:
    """Not in signature.curves: κ = 0.6 + 0.5 sin²(0.4s), τ = 0.8 cos 0.5s (torsion changes sign)."""
    return curves.frenet_serret_curve(
        lambda s: (0.6 + 0.5 * np.sin(0.4 * s) ** 2, 0.2 * np.sin(0.8 * s)),
        lambda s: (0.8 * np.cos(0.5 * s), -0.4 * np.sin(0.5 * s)), length=14.0, n=n, beta=0.8)


def _wobbly_loop(n: int = 150) -> curves.CurveTruth:
    """Not in signature.curves: (cos p + 0.3 cos 3p, sin p − 0.3 sin 3p, 0.6 sin 2p), p ∈ [0.2, 2π−0.2]."""
    def d(p: np.ndarray):
        c1, s1, c3, s3 = np.cos(p), np.sin(p), np.cos(3 * p), np.sin(3 * p)
        c2, s2 = np.cos(2 * p), np.sin(2 * p)
        st = np.column_stack
        return (st([c1 + 0.3 * c3, s1 - 0.3 * s3, 0.6 * s2]), st([-s1 - 0.9 * s3, c1 - 0.9 * c3, 1.2 * c2]),
                st([-c1 - 2.7 * c3, -s1 + 2.7 * s3, -2.4 * s2]),
                st([s1 + 8.1 * s3, -c1 + 8.1 * c3, -4.8 * c2]),
                st([c1 + 24.3 * c3, s1 - 24.3 * s3, 9.6 * s2]))
    return curves.parametric_curve(d, 0.2, 2 * np.pi - 0.2, n=n)


ACCURACY_CURVES = {
    "helix": curves.helix, "conical_helix": curves.conical_helix, "viviani": curves.viviani,
    "trefoil": curves.trefoil, "brief": curves.brief_curve, "linear_kappa": curves.linear_kappa_curve,
    "made_up (tests)": _fs_made_up, "sign-changing τ (new)": _fs_sign_changing,
    "wobbly loop (new)": _wobbly_loop,
}


def accuracy(seeds: int = 20) -> list[tuple]:
    """Median (over seeds) of the per-curve median |error| / max(|κ|, |τ|) (κ_s, τ_s: / max²),
    noise 5e-4 × extent, n = 150, default describe; the median σ̂/σ; the τ and κ medians over
    the interior / ``edge`` samples; and the share of τ samples with |error| ≤ 2 ``tau_se``
    (pooled over the seeds) in the interior / at the edge samples."""
    rows = []
    for name, make in ACCURACY_CURVES.items():
        c = make(n=150)
        sigma = 5e-4 * extent(c.xyz)
        scale = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
        errs, ratio, within = [], [], {False: [], True: []}
        for seed in range(seeds):
            x = c.xyz + np.random.default_rng(1000 + seed).normal(0.0, sigma, c.xyz.shape)
            sig = describe(Trajectory(c.t, x))
            med = [float(np.nanmedian(np.abs(getattr(sig, ch) - getattr(c, ch)))) for ch in
                   ("kappa", "tau", "kappa_s", "tau_s")]
            e_tau = np.abs(sig.tau - c.tau) / scale
            e_kappa = np.abs(sig.kappa - c.kappa) / scale
            edge = sig.flags["edge"]
            errs.append([med[0] / scale, med[1] / scale, med[2] / scale**2, med[3] / scale**2,
                         float(np.nanmedian(e_tau[~edge])), float(np.nanmedian(e_tau[edge])),
                         float(np.nanmedian(e_kappa[edge]))])
            ratio.append(noise_sigma(x, t=c.t) / sigma)
            ok = np.isfinite(e_tau) & np.isfinite(sig.tau_se)
            for side in within:
                sel = ok & (edge == side)
                within[side].append(e_tau[sel] * scale <= 2.0 * sig.tau_se[sel])
        e = np.median(errs, axis=0)
        share = [float(np.mean(np.concatenate(within[side]))) for side in (False, True)]
        rows.append((name, *e[:4], float(np.median(ratio)), *e[4:], *share))
        print(f"{name:24s} κ {e[0]:.2e} τ {e[1]:.2e} κ_s {e[2]:.2e} τ_s {e[3]:.2e} "
              f"σ̂/σ {np.median(ratio):.3f}", flush=True)
    return rows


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


def _accuracy_lines(acc: list[tuple]) -> list[str]:
    """The "Accuracy under noise" section of results/polyfit.md."""
    return [
        "## Accuracy under noise",
        "",
        "Gaussian position noise 5e-4 × extent, n = 150, blended minimum-jerk timing, default "
        "`describe`; median over 20 seeds of the median |error| relative to max(|κ|, |τ|) "
        "(κ_s, τ_s: relative to its square). Targets (issue 2): κ ≤ 1.5e-2, τ ≤ 3e-2. Every τ "
        "that is defined is counted (``max_rel_se = inf``, the default). τ interior / edge: the "
        "same median over the samples not flagged / flagged ``edge`` (the first and last "
        "max(m_j) samples); κ edge likewise. τ 2-se share: the fraction of τ samples (pooled "
        "over the seeds) with |error| ≤ 2 ``tau_se``, interior / edge (issue 13's calibration "
        "target is 0.85–0.99).",
        "",
        "| curve | κ | τ | κ_s | τ_s | σ̂/σ (median) | κ, τ targets | τ interior | τ edge | κ edge "
        "| τ 2-se share interior / edge |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
        *[f"| {r[0]} | {r[1]:.2e} | {r[2]:.2e} | {r[3]:.2e} | {r[4]:.2e} | {r[5]:.3f} | "
          f"{'met' if r[1] <= 1.5e-2 else 'MISSED'}, {'met' if r[2] <= 3e-2 else 'MISSED'} | "
          f"{r[6]:.2e} | {r[7]:.2e} | {r[8]:.2e} | {r[9]:.3f} / {r[10]:.3f} |" for r in acc],
        "",
    ]


def accuracy_only() -> None:
    """Re-measure only the accuracy table and replace that section of results/polyfit.md (the
    throughput table needs an idle machine)."""
    out = Path(__file__).resolve().parent / "results" / "polyfit.md"
    text = out.read_text(encoding="utf-8")
    head = text.split("## Accuracy under noise", 1)[0]
    acc = accuracy()
    lines = _accuracy_lines(acc)
    out.write_text(head + "\n".join(lines), encoding="utf-8")
    print(f"wrote {out}")


NONUNIFORM_CASE = "describe, window=9, non-uniform t"
"""The throughput row of jittered timestamps (issue 16's non-uniform target), re-measured alone by
``--nonuniform-only``."""


def nonuniform_only() -> None:
    """Re-measure only the non-uniform throughput row (best of 3 after a warm-up, as
    :func:`main`) and replace it in results/polyfit.md, with a note of the run (date, load, the
    previous row) under the table; the rest of the file is kept."""
    out = Path(__file__).resolve().parent / "results" / "polyfit.md"
    text = out.read_text(encoding="utf-8")
    tj = curve(200_000, jitter=True)
    load0 = os.getloadavg()[0]
    describe(tj, window=9, degree=6)  # warm-up (compiled kernels loaded, caches, page faults)
    wall, cpu = best_of(lambda: describe(tj, window=9, degree=6))
    row = f"| {NONUNIFORM_CASE} | {tj.t.size} | {wall:.3f} | {cpu:.3f} | {tj.t.size / cpu / 1e6:.2f} |"
    lines = text.split("\n")
    k = next(i for i, line in enumerate(lines) if line.startswith(f"| {NONUNIFORM_CASE} |"))
    old = lines[k]
    lines[k] = row
    end = next(i for i in range(k, len(lines)) if not lines[i].startswith("|"))
    lines.insert(end, "")
    lines.insert(end + 1, f"The non-uniform row re-measured alone (`--nonuniform-only`, "
                          f"{time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, load average "
                          f"{load0:.1f} / {os.getloadavg()[0]:.1f} before / after); it was: {old}")
    out.write_text("\n".join(lines), encoding="utf-8")
    print(row)
    print(f"wrote {out}")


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
        (NONUNIFORM_CASE, tj.t.size, lambda: describe(tj, window=9, degree=6)),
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
    acc = accuracy()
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
        "Previously committed results (before the Toeplitz-product fits, the compiled invariants/"
        "degenerate kernels and the cheaper window choice): fit+invariants w=9 3.07, w=41 1.92; "
        "describe window=9 1.33, window=41 1.38, default 0.62, non-uniform 0.21 M samples/s.",
        "Timings vary ±30 % with the load of the shared machine.",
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
        *_accuracy_lines(acc),
    ]
    out = Path(__file__).resolve().parent / "results" / "polyfit.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {out}")


def _parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """One optional section flag; no flag runs everything and rewrites the results file."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--accuracy-only", action="store_true", help="replace the accuracy section only")
    g.add_argument("--nonuniform-only", action="store_true", help="replace the non-uniform row only")
    return p.parse_args(argv)


if __name__ == "__main__":
    args = _parse_args()
    if args.accuracy_only:
        accuracy_only()
    elif args.nonuniform_only:
        nonuniform_only()
    else:
        main()
