"""Benchmark: the fitted start pose (reproduce.pose) against the estimator's Frenet pose —
describe → reproduce error without alignment on analytic curves under noise, on real MSR
Action3D hand trajectories, edge down-weighting, and the fit's cost. Writes bench/results/pose.md.

    python bench/bench_pose.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
from trajsig.reproduce.pose import with_fitted_pose
from trajsig.reproduce.reproduce import reproduce
from trajsig.signature import curves
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.matching.alignment import aligned_errors
from trajsig.signature.trajectory import Trajectory

OUT = Path(__file__).resolve().parent / "results" / "pose.md"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "trajectories" / "msr_action3d_real3d"


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _frenet(sig):
    return sig.replace(start=sig.extras["frenet_start"], frame=sig.extras["frenet_frame"])


def curve_table(seeds: int) -> list[str]:
    rows = ["| curve | noise / extent | Frenet pose rms/L | fitted pose rms/L | shape (aligned) rms/L |"
            " fitted max/L |", "| --- | --- | --- | --- | --- | --- |"]
    makers = {"helix": lambda: curves.helix(n=150), "brief": lambda: curves.brief_curve(n=150),
              "trefoil": lambda: curves.trefoil(n=150), "viviani": lambda: curves.viviani(n=150)}
    for name, make in makers.items():
        c = make()
        ext, length = extent(c.xyz), c.length
        for noise in (0.0, 1e-3, 3e-3):
            rng = np.random.default_rng(11)
            fr, fi, sh, mx = [], [], [], []
            for _ in range(1 if noise == 0 else seeds):
                tr = Trajectory(c.t, c.xyz + rng.normal(0, noise * ext, c.xyz.shape))
                sig = with_fitted_pose(describe(tr))
                rep = reproduce(sig).xyz
                fi.append(_rms(rep, c.xyz) / length)
                mx.append(np.abs(rep - c.xyz).max() / length)
                sh.append(aligned_errors(c.xyz, rep)[0] / length)
                fr.append(_rms(reproduce(_frenet(sig)).xyz, c.xyz) / length)
            rows.append(f"| {name} | {noise:g} | {np.mean(fr):.2e} | {np.mean(fi):.2e} | {np.mean(sh):.2e} |"
                        f" {np.mean(mx):.2e} |")
    return rows


def weight_table(seeds: int) -> list[str]:
    rows = ["| weight of `edge` samples | helix rms/L | brief rms/L | trefoil rms/L |",
            "| --- | --- | --- | --- |"]
    cs = [curves.helix(n=150), curves.brief_curve(n=150), curves.trefoil(n=150)]
    for we in (1.0, 0.5, 0.25, 0.0):
        cells = []
        for c in cs:
            rng = np.random.default_rng(5)
            errs = []
            for _ in range(seeds):
                tr = Trajectory(c.t, c.xyz + rng.normal(0, 1e-3 * extent(c.xyz), c.xyz.shape))
                sig = describe(tr)
                w = np.where(sig.flags["edge"], we, 1.0)
                errs.append(_rms(reproduce(with_fitted_pose(sig, weights=w)).xyz, c.xyz) / c.length)
            cells.append(f"{np.mean(errs):.2e}")
        rows.append(f"| {we:g} | " + " | ".join(cells) + " |")
    return rows


def msr_table(limit: int) -> list[str]:
    if not DATA.is_dir():
        return ["(shared data absent)"]
    rows = ["| file | samples | arc length (m) | Frenet pose rms (mm) | fitted pose rms (mm) |"
            " best rigid alignment rms (mm) |", "| --- | --- | --- | --- | --- | --- |"]
    files = [f for f in sorted(DATA.glob("a09_s0*_e0*_skeleton3D.txt")) if f.stat().st_size > 0][:limit]
    for f in files:
        arr = np.loadtxt(f)
        if not np.any(arr):
            continue
        hand = arr.reshape(-1, 20, 4)[:, 11, :3]
        tr = Trajectory(np.arange(len(hand)) / 15.0, hand)
        sig = describe(tr)
        fs = with_fitted_pose(sig, tr)
        rep = reproduce(fs).xyz
        frenet = 1e3 * _rms(reproduce(sig).xyz, hand)
        rows.append(f"| {f.name} | {len(sig)} | {tr.arc_length():.3f} | {frenet:.1f} |"
                    f" {1e3 * _rms(rep, hand):.1f} | {1e3 * aligned_errors(hand, rep)[0]:.1f} |")
    return rows


def timing_table(sizes: tuple[int, ...]) -> list[str]:
    rows = ["| samples M | describe (ms) | with_fitted_pose (ms, best of 3) |", "| --- | --- | --- |"]
    for n in sizes:
        c = curves.brief_curve(n=n)
        t0 = time.perf_counter()
        sig = describe(c.trajectory)
        t_d = time.perf_counter() - t0
        with_fitted_pose(sig)  # JIT warm-up
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            with_fitted_pose(sig)
            best = min(best, time.perf_counter() - t0)
        rows.append(f"| {n} | {1e3 * t_d:.1f} | {1e3 * best:.2f} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer noise seeds and files")
    args = ap.parse_args()
    seeds = 2 if args.quick else 5
    t0 = time.perf_counter()
    cpu = platform.processor() or platform.machine()
    parts = [
        "# Fitted start pose (reproduce.pose) vs the estimator's Frenet pose",
        "",
        f"`python bench/bench_pose.py{' --quick' if args.quick else ''}` on {cpu},"
        f" {os.cpu_count()} CPUs, Python {platform.python_version()}.",
        "",
        "describe (polyfit, defaults) → reproduce (darboux) from the stored pose, distances to the TRUE",
        f"curve at equal times, no alignment; Gaussian noise σ = factor × extent, mean over {seeds} seeds.",
        "The shape column is the same reproduction after its best rigid alignment to the truth: the",
        "fitted pose leaves nothing for an alignment to remove.",
        "",
        *curve_table(seeds),
        "",
        "## Down-weighting the `edge` samples (noise 1e-3 × extent)",
        "",
        "Uniform weights (the default) were best in every column when this was written, although the",
        "edge samples are extrapolations; the fit uses all samples.",
        "",
        *weight_table(seeds),
        "",
        "## Real data: MSR Action3D 'draw circle', right hand (Kinect skeleton, 15 fps)",
        "",
        "Li, Zhang, Liu, *Action recognition based on a bag of 3D points*, CVPR workshops 2010;",
        "`/work/shared/data/trajectories/msr_action3d_real3d/`. Distances to the recorded positions.",
        "",
        *msr_table(3 if args.quick else 8),
        "",
        "## Cost",
        "",
        *timing_table((150, 2000) if args.quick else (150, 2000, 20000)),
        "",
        f"Total benchmark time {time.perf_counter() - t0:.1f} s.",
        "",
    ]
    atomic_write_text(OUT, "\n".join(parts))
    print(OUT.read_text())


if __name__ == "__main__":
    main()
