"""Benchmark: reproduction integrators — throughput (steps/s), accuracy against exact curves,
frame orthonormality. Writes bench/results/reproduce.md.

    python bench/bench_reproduce.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
from trajsig.reproduce.frames import accumulate_frames, orthonormality_error, rotvec_to_quat
from trajsig.reproduce.integrators import euler_python, integrate_darboux, integrate_euler, integrate_magnus4
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.speed import step_lengths
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.signature_type import Signature

OUT = Path(__file__).resolve().parent / "results" / "reproduce.md"


def _best(fn, repeats: int, clock=time.perf_counter) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def end_to_end(n: int, repeats: int) -> tuple[float, float, float]:
    """reproduce() of an n-sample signature with a speed channel (speed resolution, channel
    conditioning, integration, orthonormality column): best wall time and best process CPU time
    (s; CPU time is what the call costs when other jobs share the cores), and the max position
    error against a reference integration of the same channels with the integrator alone."""
    k, ks, t, ts, _ = _channels(n - 1)
    tt = np.arange(n) * 0.01
    sig = Signature(t=tt, kappa=k, kappa_s=ks, tau=t, tau_s=ts, speed=np.ones(n))
    reproduce(sig.slice(0, 50))  # compile
    wall = _best(lambda: reproduce(sig), repeats)
    cpu = _best(lambda: reproduce(sig), repeats, time.process_time)
    ref, _ = integrate_darboux(k, t, step_lengths(tt, np.ones(n)), np.zeros(3), np.eye(3), kappa_s=ks,
                               tau_s=ts)
    return wall, cpu, float(np.abs(reproduce(sig).xyz - ref).max())


def _channels(n: int):
    s = np.arange(n + 1) * 0.01
    k = 1 + 0.3 * np.sin(s)
    ks = 0.3 * np.cos(s)
    t = 0.5 + 0.2 * np.cos(0.7 * s)
    ts = -0.14 * np.sin(0.7 * s)
    return k, ks, t, ts, np.full(n, 0.01)


def throughput(n: int, repeats: int, python_n: int) -> list[tuple[str, int, float]]:
    k, ks, t, ts, h = _channels(n)
    z, eye = np.zeros(3), np.eye(3)
    integrate_darboux(k[:10], t[:10], h[:9], z, eye)  # compile the cumulative-product kernel
    integrate_euler(k[:10], t[:10], h[:9], h[:9], z, eye)
    rows = [
        ("darboux (compiled loop, 2 helix pieces per step)", n,
         _best(lambda: integrate_darboux(k, t, h, z, eye, kappa_s=ks, tau_s=ts), repeats)),
        ("magnus4", n, _best(lambda: integrate_magnus4(k, ks, t, ts, h, z, eye), repeats)),
        ("euler, paper Eqs. 7-12 (numba loop)", n,
         _best(lambda: integrate_euler(k, t, h, h, z, eye), repeats)),
    ]
    q = rotvec_to_quat(np.stack([t[:-1], np.zeros(n), k[:-1]], axis=1) * h[:, None])
    rows.append(("cumulative product only: compiled loop", n,
                 _best(lambda: accumulate_frames(eye, q, "loop"), repeats)))
    rows.append(("cumulative product only: Hillis-Steele scan (numpy)", n,
                 _best(lambda: accumulate_frames(eye, q, "scan"), repeats)))
    kp, tp, hp = k[:python_n + 1], t[:python_n + 1], h[:python_n]
    rows.append(("euler, plain Python loop (baseline)", python_n,
                 _best(lambda: euler_python(kp, tp, hp, hp, z, eye), 1)))
    return rows


def _darboux_one_piece(c) -> float:
    """Error / L of darboux with one helix piece per step (the pre-substep default)."""
    h = step_lengths(c.t, c.speed, order=4)
    xyz, _ = integrate_darboux(c.kappa, c.tau, h, c.xyz[0], c.frames()[0], kappa_s=c.kappa_s,
                               tau_s=c.tau_s, substeps=1)
    return float(np.abs(xyz - c.xyz).max() / c.length)


def accuracy() -> list[tuple[str, float, int, float, float, float, float]]:
    out = []
    makers = {
        "brief κ=1+0.3 sin s, τ=0.5+0.2 cos 0.7s (L=12)": curves.brief_curve,
        "trefoil": curves.trefoil,
        "viviani": curves.viviani,
        "conical helix": curves.conical_helix,
    }
    for name, make in makers.items():
        for beta in (0.7, 1.0):
            for n in (100, 150, 200):
                c = make(n=n, beta=beta)
                errs = [float(np.abs(reproduce(c.signature(), Variant(integrator=i)).xyz - c.xyz).max()
                              / c.length) for i in ("euler", "darboux", "magnus4")]
                out.append((name, beta, n, errs[0], _darboux_one_piece(c), *errs[1:]))
    c = curves.helix(n=150, beta=0.0)
    errs = [float(np.abs(reproduce(c.signature(), Variant(integrator=i)).xyz - c.xyz).max() / c.length)
            for i in ("euler", "darboux", "magnus4")]
    out.append(("helix, constant speed", 0.0, 150, errs[0], _darboux_one_piece(c), *errs[1:]))
    return out


def orthonormality(n: int) -> tuple[float, float]:
    k, _, t, _, h = _channels(n)
    _, f_d = integrate_darboux(k, t, h * 5, np.zeros(3), np.eye(3))
    _, f_e = integrate_euler(k, t, h * 5, h * 5, np.zeros(3), np.eye(3))
    return float(orthonormality_error(f_d).max()), float(orthonormality_error(f_e).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    args = ap.parse_args()
    n = 100_000 if args.quick else 1_000_000
    rows = throughput(n, 2 if args.quick else 3, 20_000 if args.quick else 100_000)
    acc = accuracy()
    orth_d, orth_e = orthonormality(100_000)
    e2e_n = 100_000
    e2e_wall, e2e_cpu, e2e_err = end_to_end(e2e_n, 5 if args.quick else 10)
    py_rate = next(r for r in rows if "plain Python" in r[0])
    py_rate = py_rate[1] / py_rate[2]
    lines = [
        "# Reproduction integrators: throughput and accuracy",
        "",
        f"`python bench/bench_reproduce.py{' --quick' if args.quick else ''}` — "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"{platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} logical CPUs shared with other jobs (load average "
        f"{os.getloadavg()[0]:.1f} at the end; timings are best of several runs and noisy). "
        "numpy " + np.__version__ + ".",
        "",
        "## Throughput",
        "",
        "| integrator | steps | time (s) | steps/s | vs Python-loop Euler |",
        "|---|---|---|---|---|",
    ]
    for name, steps, sec in rows:
        rate = steps / sec
        lines.append(f"| {name} | {steps:,} | {sec:.3f} | {rate:,.0f} | {rate / py_rate:,.0f}× |")
    lines += [
        "",
        "Target: `darboux` ≥ 1 million steps per second.",
        "",
        "## `reproduce()` end to end",
        "",
        f"A {e2e_n:,}-sample signature with speed channel (κ = 1 + 0.3 sin s, τ = 0.5 + 0.2 cos 0.7s): "
        "speed resolution, channel conditioning (τ fill, κ_s/τ_s gates), order-4 step lengths, "
        "darboux integration, the orthonormality column.",
        "",
        "| clock | time (s) | steps/s |",
        "|---|---|---|",
        f"| wall (best of runs) | {e2e_wall:.4f} | {e2e_n / e2e_wall:,.0f} |",
        f"| process CPU (best of runs) | {e2e_cpu:.4f} | {e2e_n / e2e_cpu:,.0f} |",
        "",
        f"Max position difference from the integrator alone on the same channels: {e2e_err:.1e} "
        "(the gates keep every exact derivative sample). Target: ≥ 1 million steps per second.",
        "",
        "## Accuracy (max position error / arc length, exact signatures with speed channel, "
        "blended minimum-jerk timing β; β = 1 is pure minimum jerk, zero speed at both ends)",
        "",
        "`darboux` integrates 2 helix pieces per sample step (`DARBOUX_SUBSTEPS`); the column "
        "'darboux, 1 piece' is the same method with one piece per step, for comparison.",
        "",
        "| curve | β | samples | euler (paper) | darboux, 1 piece | darboux | magnus4 |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, beta, m, e, d1, d, g in acc:
        lines.append(f"| {name} | {beta:g} | {m} | {e:.2e} | {d1:.2e} | {d:.2e} | {g:.2e} |")
    lines += [
        "",
        "Targets: darboux ≤ 1e-3, magnus4 ≤ 1e-5, constant-speed helix (darboux) ≤ 1e-9.",
        "",
        "## Frame orthonormality after 100,000 steps (max |FᵀF − I|)",
        "",
        f"- darboux: {orth_d:.1e}",
        f"- euler (paper, per-vector normalisation Eq. 9): {orth_e:.1e}",
        "",
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
