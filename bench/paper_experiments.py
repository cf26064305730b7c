"""Wu & Li (2010) Sections 6.3–6.4 on synthetic sign-like trajectories (and a few real ones).

50 seeded sign-like smooth 3-D paths (random low-order Fourier curves without cusps, blended
minimum-jerk timing along the path, 25 Hz, 23–187 samples, hand-sized: metres) are described
(joint estimator = the paper's robust signature, and polyfit), reproduced with the paper's
``euler`` and with ``darboux``, and measured (ū of Eq. 15 between the reproduction's own
signature and the reference, positional RMS / max after rigid alignment). Then one row per
Section-4 variant with the parameters of the paper's Figs. 14–24. Writes
bench/results/paper_experiments.md.

    python bench/paper_experiments.py [--n 50] [--seed 2010]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.integrate import cumulative_trapezoid
from trajsig.reproduce.metrics import reproduction_metrics
from trajsig.reproduce.reproduce import reproduce
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import validate_frame
from trajsig.signature.estimation.describe import describe
from trajsig.signature.matching.alignment import align
from trajsig.signature.trajectory import Trajectory

OUT = Path(__file__).resolve().parent / "results" / "paper_experiments.md"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "trajectories" / "msr_action3d_real3d"
RATE_HZ = 25.0
FRAME_15 = np.eye(3)
FRAME_16 = validate_frame([-0.119, 0.588, 0.8, -0.98, -0.199, 0.0])


def _fourier_path(rng: np.random.Generator, harmonics: int):
    m = np.arange(1, harmonics + 1)
    amp = (0.12 / m**1.5)[:, None]
    a = rng.normal(size=(harmonics, 3)) * amp
    b = rng.normal(size=(harmonics, 3)) * amp
    w = np.pi * m[None, :]

    def r(p: np.ndarray, d: int = 0) -> np.ndarray:
        ph = w * p[:, None]
        c, s = np.cos(ph), np.sin(ph)
        wd = w**d
        # d-th derivative of cos/sin: cycle (cos, −sin, −cos, sin)
        dc = [c, -s, -c, s][d % 4]
        ds = [s, c, -s, -c][d % 4]
        return (wd * dc) @ a + (wd * ds) @ b
    return r


def sign_like(rng: np.random.Generator, n: int, beta: float = 0.7) -> Trajectory:
    """A smooth sign-like 3-D path with n samples at 25 Hz (metres).

    A random low-order Fourier curve (2–3 harmonics per axis, ~0.1 m amplitudes, C∞), redrawn
    until it is resolvable at n samples — no cusp or corner: κ·(L/n) ≤ 0.2 rad per sample,
    κ·L ≤ 40 and |τ|·L ≤ 60 — and sampled with blended minimum-jerk timing along its length.
    """
    pg = np.linspace(0.0, 1.0, 8001)
    while True:
        r = _fourier_path(rng, int(rng.integers(2, 4)))
        d1, d2, d3 = r(pg, 1), r(pg, 2), r(pg, 3)
        c = np.cross(d1, d2)
        cn = np.linalg.norm(c, axis=1)
        v = np.linalg.norm(d1, axis=1)
        sg = cumulative_trapezoid(v, pg, initial=0.0)
        length = sg[-1]
        kappa = cn / v**3
        tau = np.einsum("ij,ij->i", c, d3) / np.maximum(cn, 1e-300) ** 2
        if (kappa.max() * length / n <= 0.2 and kappa.max() * length <= 40
                and np.abs(tau).max() * length <= 60):
            break
    u = np.linspace(0.0, 1.0, n)
    s_target = length * ((1 - beta) * u + beta * (10 * u**3 - 15 * u**4 + 6 * u**5))
    return Trajectory(np.arange(n) / RATE_HZ, r(np.interp(s_target, sg, pg)))


def _dataset(count: int, seed: int) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    sizes = np.round(np.linspace(23, 187, count)).astype(int)
    rng.shuffle(sizes)
    return [sign_like(rng, int(m)) for m in sizes]


def _msr(limit: int) -> list[tuple[str, Trajectory]]:
    """Right-hand paths of MSR Action3D 'draw x', 'draw tick', 'draw circle' (classes 7–9)."""
    out = []
    if not DATA.is_dir():
        return out
    for cls in (7, 8, 9):
        for path in sorted(DATA.glob(f"a{cls:02d}_s0[1-3]_e01_skeleton3D.txt")):
            rows = np.loadtxt(path)
            if rows.size == 0 or not np.any(rows):
                continue
            hand = rows.reshape(-1, 20, 4)[:, 12, :3]
            out.append((path.name, Trajectory.from_positions(hand, rate_hz=15.0)))
    return out[:limit]


def _described(traj: Trajectory, sig) -> Trajectory:
    k0 = int(sig.params.get("source_start", 0)) + sig.lost_start
    return traj.slice(k0, k0 + len(sig))


def _rel(x: float, traj: Trajectory) -> float:
    return x / traj.arc_length()


def basic_table(trajs: list[Trajectory], estimators: tuple[str, ...]) -> tuple[list[str], dict]:
    rows = []
    stats: dict = {}
    for est in estimators:
        sigs = [describe(traj, estimator=est) for traj in trajs]
        for integ, speed_from in (("euler", "auto"), ("darboux", "auto"), ("euler", "paper")):
            ub, rms, mx, fails = [], [], [], 0
            for traj, sig in zip(trajs, sigs, strict=True):
                try:
                    rep = reproduce(sig, Variant(integrator=integ, speed_from=speed_from))
                    m = reproduction_metrics(sig, rep, traj)
                except ValueError:
                    fails += 1
                    continue
                if not (np.isfinite(m["ubar"]) and np.isfinite(m["max"])):
                    fails += 1
                    continue
                ref = _described(traj, sig)
                ub.append(m["ubar"])
                rms.append(_rel(m["rms"], ref))
                mx.append(_rel(m["max"], ref))
            label = f"{integ}" + (" + Eq. 8 speed (paper as printed)" if speed_from == "paper" else
                                  " + speed channel")
            stats[(est, integ, speed_from)] = ((np.mean(ub), np.median(ub), np.mean(mx)) if ub
                                               else (np.nan, np.nan, np.nan))
            if ub:
                rows.append(f"| {est} | {label} | {len(ub)} | {np.mean(ub):.4f} | {np.median(ub):.4f} | "
                            f"{np.mean(rms):.2e} | {np.mean(mx):.2e} | {np.max(mx):.2e} | {fails} |")
            else:
                rows.append(f"| {est} | {label} | 0 | — | — | — | — | — | {fails} |")
    return rows, stats


def _variant_specs() -> list[tuple[str, dict, Callable]]:
    """(label, reproduce kwargs, geometric check(base, rep, sig) -> error in L)."""

    def moved(start, frame):
        def check(base, rep, sig):
            r = frame @ sig.frame.T if frame is not None else np.eye(3)
            p0 = np.asarray(start if start is not None else base.xyz[0])
            return float(np.abs(rep.xyz - ((base.xyz - base.xyz[0]) @ r.T + p0)).max())
        return check

    def scaled(delta, start):
        def check(base, rep, sig):
            return float(np.abs(rep.xyz - (np.asarray(start) + delta * (base.xyz - base.xyz[0]))).max())
        return check

    def gained(delta):
        def check(base, rep, sig):
            ref = reproduce(sig, Variant(scale=delta, frame=FRAME_16))
            return float(np.abs(rep.xyz - ref.xyz).max())
        return check

    def resampled(step):
        def check(base, rep, sig):
            return float(abs(rep.arc_length() - base.arc_length()))
        return check

    def skipped(first, last):
        def check(base, rep, sig):
            piece = base.xyz[first:len(base) - last]
            return float(align(piece, rep.xyz).max)
        return check

    s18 = [-50.0, 30.0, -160.0]
    return [
        ("Fig. 14 start [10 20 30]", Variant(start=[10, 20, 30]), moved([10, 20, 30], None)),
        ("Fig. 15 frame T=[1 0 0], N=[0 1 0]", Variant(frame=FRAME_15), moved(None, FRAME_15)),
        ("Fig. 16 frame T=[-0.119 0.588 0.8], N=[-0.98 -0.199 0]", Variant(frame=FRAME_16),
         moved(None, FRAME_16)),
        ("Fig. 17 start [10 20 30] + frame I", Variant(start=[10, 20, 30], frame=FRAME_15),
         moved([10, 20, 30], FRAME_15)),
        ("Fig. 18 scale 0.58, start [-50 30 -160]", Variant(scale=0.58, start=s18), scaled(0.58, s18)),
        ("Fig. 19 scale 1.7, start [-50 30 -160]", Variant(scale=1.7, start=s18), scaled(1.7, s18)),
        ("Fig. 20 speed gain Δ = 3.2 (frame of Fig. 16)", Variant(speed_gain=3.2, frame=FRAME_16),
         gained(3.2)),
        ("Fig. 21 resample step 0.5", Variant(resample_step=0.5), resampled(0.5)),
        ("Fig. 22 resample step 2", Variant(resample_step=2.0), resampled(2.0)),
        ("Fig. 21 step 0.5, hermite resampling", Variant(resample_step=0.5, resample_method="hermite"),
         resampled(0.5)),
        ("Fig. 23 skip last 12", Variant(skip_last=12), skipped(0, 12)),
        ("Fig. 24 skip first 9", Variant(skip_first=9), skipped(9, 0)),
        ("reverse (Section 4.3)", Variant(reverse=True),
         lambda base, rep, sig: float(np.abs(rep.xyz - base.xyz[::-1]).max())),
    ]


def variant_table(trajs: list[Trajectory], estimator: str) -> list[str]:
    sigs = [describe(t, estimator=estimator) for t in trajs]
    bases = [reproduce(s) for s in sigs]
    rows = []
    for label, kw, check in _variant_specs():
        ub, geo, lratio = [], [], []
        for traj, sig, base in zip(trajs, sigs, bases, strict=True):
            rep = reproduce(sig, kw)
            align_scale = kw.scales_geometry
            m = reproduction_metrics(sig, rep, traj, align_scale=align_scale)
            ub.append(m["ubar"])
            geo.append(check(base, rep, sig) / base.arc_length())
            lratio.append(rep.arc_length() / base.arc_length())
        rows.append(f"| {label} | {np.mean(ub):.4f} | {np.median(ub):.4f} | {np.mean(lratio):.4f} | "
                    f"{np.max(geo):.1e} |")
    return rows


def real_table(items: list[tuple[str, Trajectory]]) -> list[str]:
    rows = []
    for name, traj in items:
        sig = describe(traj)
        ref = _described(traj, sig)
        cells = []
        for integ in ("euler", "darboux"):
            m = reproduction_metrics(sig, reproduce(sig, Variant(integrator=integ)), traj)
            cells.append(f"{m['ubar']:.3f} | {_rel(m['rms'], ref):.3f} | {m['arc_length_ratio']:.3f}")
        rows.append(f"| {name} | {len(traj)} | {' | '.join(cells)} |")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50, help="number of synthetic trajectories (default 50)")
    ap.add_argument("--seed", type=int, default=2010)
    ap.add_argument("--real", type=int, default=9, help="number of real MSR trajectories (0: none)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    trajs = _dataset(args.n, args.seed)
    basic, stats = basic_table(trajs, ("joint", "polyfit"))
    t1 = time.perf_counter()
    variants = variant_table(trajs, "polyfit")
    t2 = time.perf_counter()
    real = real_table(_msr(args.real)) if args.real else []
    t3 = time.perf_counter()
    sizes = [len(t) for t in trajs]
    lines = [
        "# Wu & Li (2010) Sections 6.3–6.4 reproduced",
        "",
        f"`python bench/paper_experiments.py --n {args.n} --seed {args.seed}` "
        f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; {t3 - t0:.0f} s).",
        "",
        f"Data: {args.n} synthetic sign-like trajectories, {min(sizes)}–{max(sizes)} samples at "
        f"{RATE_HZ:g} Hz (random 2–3-harmonic Fourier curves, ~0.1 m amplitudes, redrawn until "
        "resolvable: turning ≤ 0.2 rad per sample, κL ≤ 40, |τ|L ≤ 60; blended minimum-jerk timing "
        "β = 0.7 along the path; clean). ū is Eq. 15, 2u/(P+Q), between the "
        "signature of the reproduction (described with the same estimator) and the reference "
        "signature, DTW with the project's default features (arc-length-normalised channels, "
        "symmetric2 step; `signature.matching.compare`). Positional errors are after the best rigid motion, "
        "relative to the arc length of the described stretch. The paper reports ū = 0.0149 for 50 "
        "reproductions of real signs (23–187 points, unstated units and DTW settings); only the "
        "ratios below are comparable.",
        "",
        "## Basic reproduction (Section 6.2/6.4): the paper's method against the Darboux integrator",
        "",
        "| estimator | integrator | n ok | mean ū | median ū | mean RMS / L | mean max / L | worst max / L "
        "| failed |",
        "|---|---|---|---|---|---|---|---|---|",
        *basic,
        "",
    ]
    for est in ("joint", "polyfit"):
        e, d = stats[(est, "euler", "auto")], stats[(est, "darboux", "auto")]
        lines.append(f"- {est}: euler / darboux — mean ū {e[0] / d[0]:.1f}×, median ū {e[1] / d[1]:.1f}×, "
                     f"mean max position error {e[2] / d[2]:.0f}×.")
    lines += [
        "",
        "The mean ū is dominated by a few trajectories whose re-described κ_s, τ_s spike (ū weights "
        "them by ℓ, ℓ²); the median is the robust summary. 'Eq. 8 speed' recovers v = κ̇/κ_s as "
        "printed; it is non-finite or blows up where κ_s ≈ 0, which is why the signature carries a "
        "speed channel.",
        "",
        "## Section-4 variants (Figs. 14–24 parameters), polyfit signatures, darboux",
        "",
        "Geometric check: the variant against its meaning — translated / rotated / scaled copy of the "
        "base reproduction (Figs. 14–19), the scaled copy (Fig. 20, Eq. 14), equal arc length "
        "(Figs. 21–22, |ΔL|/L), the matching piece of the full reproduction after rigid alignment "
        "(Figs. 23–24), the base backwards (reverse). ū against the full reference signature "
        "(plain DTW, so partial reproductions pay for the missing samples, as in the paper's "
        "Fig. 28: 0.136).",
        "",
        "| variant | mean ū | median ū | arc length / base | worst geometric error / L |",
        "|---|---|---|---|---|",
        *variants,
        "",
    ]
    if real:
        lines += [
            "## Real hand trajectories (MSR Action3D, right hand, classes draw x / tick / circle)",
            "",
            "Li, Zhang & Liu, CVPR-W 2010 (via github.com/yavuzKomecoglu/MSR-Action-Recognition, "
            "see shared/data SOURCE.txt). Kinect skeletons at ~15 fps, 13–60 noisy samples, no "
            "smoothing; polyfit signatures.",
            "",
            "| file | samples | euler ū | euler RMS / L | euler L ratio | darboux ū | darboux RMS / L "
            "| darboux L ratio |",
            "|---|---|---|---|---|---|---|---|",
            *real,
            "",
            "On such short noisy recordings the signature has sharp κ spikes at turns and both "
            "integrators drift by a sizeable fraction of the path; the arc length is kept.",
            "",
        ]
    lines.append(f"Timing: basic {t1 - t0:.0f} s, variants {t2 - t1:.0f} s, real {t3 - t2:.0f} s.")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
