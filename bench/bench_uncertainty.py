"""Are the per-sample standard errors honest? Calibration on held-out curves, Monte Carlo, cost.

Held-out curve families (not used to develop the estimators): exact Frenet–Serret ODE curves
(scipy DOP853 from chosen κ(s), τ(s), ``signature.curves.frenet_serret_curve``) traversed with a
pure minimum-jerk speed profile (β = 1: zero speed at both ends, like a hand), 99 and 180
samples, Gaussian position noise 5e-4 and 2e-3 × extent, default ``describe``. Interior = all
but 5 samples at each end. Per family × noise × channel: the share of interior samples whose
estimate is within 2 se of the truth (among finite estimates; target 0.85–0.99), the ratio
median se / median |error| (target ≤ 3), and the share of interior samples with a finite value.

Run: ``python bench/bench_uncertainty.py`` (writes bench/results/uncertainty.md; ~3 min;
``SEEDS`` noise draws per row, default 8).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from trajsig.signature import curves
from trajsig.signature.estimation import describe as describe_mod
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory

TRIM = 5
NOISES = (5e-4, 2e-3)
CHANNELS = ("kappa", "tau", "kappa_s", "tau_s")


def _prof(f, df):
    return lambda s: (f(s), df(s))


FAMILIES = {
    "wave": (_prof(lambda s: 0.9 + 0.4 * np.sin(0.6 * s), lambda s: 0.24 * np.cos(0.6 * s)),
             _prof(lambda s: 0.35 * np.cos(0.45 * s), lambda s: -0.1575 * np.sin(0.45 * s)), 14.0),
    "spiral": (_prof(lambda s: 0.4 + 1.2 * np.exp(-s / 5), lambda s: -0.24 * np.exp(-s / 5)),
               _prof(lambda s: 0.15 + 0.04 * s, lambda s: np.full_like(s, 0.04)), 12.0),
    "bump": (_prof(lambda s: 0.5 + 0.8 * np.exp(-(((s - 6) / 2) ** 2)),
                   lambda s: -0.4 * (s - 6) * np.exp(-(((s - 6) / 2) ** 2))),
             _prof(lambda s: 0.5 * np.tanh((s - 6) / 3), lambda s: (0.5 / 3) / np.cosh((s - 6) / 3) ** 2),
             12.0),
    "twist": (_prof(lambda s: 1.2 / (1 + 0.02 * s**2), lambda s: -0.048 * s / (1 + 0.02 * s**2) ** 2),
              _prof(lambda s: 0.1 + 0.6 * np.sin(0.5 * s), lambda s: 0.3 * np.cos(0.5 * s)), 11.0),
}


def family_curve(name: str, n: int) -> curves.CurveTruth:
    kap, tau, length = FAMILIES[name]
    return curves.frenet_serret_curve(kap, tau, length, n=n, duration=3.0, beta=1.0)


def calibration(c: curves.CurveTruth, noise: float, seeds: int, **kw) -> dict[str, dict[str, float]]:
    """Per channel: 2-se share, median se / median |error|, finite share (interior, pooled)."""
    sigma = noise * extent(c.xyz)
    n = len(c.t)
    inner = slice(TRIM, n - TRIM)
    pooled: dict[str, list] = {ch: [[], [], []] for ch in CHANNELS}
    for seed in range(seeds):
        rng = np.random.default_rng(1000 + seed)
        sig = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)), **kw)
        for ch in CHANNELS:
            est, se = getattr(sig, ch)[inner], getattr(sig, ch + "_se")[inner]
            pooled[ch][0].append(np.abs(est - getattr(c, ch)[inner]))
            pooled[ch][1].append(se)
            pooled[ch][2].append(np.isfinite(est))
    out = {}
    for ch, (err, se, fin) in pooled.items():
        err, se, fin = np.concatenate(err), np.concatenate(se), np.concatenate(fin)
        ok = np.isfinite(err) & np.isfinite(se)
        out[ch] = {"share2": float(np.mean(err[ok] <= 2 * se[ok])) if ok.any() else float("nan"),
                   "se_over_err": float(np.median(se[ok]) / np.median(err[ok])) if ok.any() else float("nan"),
                   "finite": float(np.mean(fin))}
    return out


def monte_carlo(c: curves.CurveTruth, noise: float, draws: int) -> dict[str, float]:
    """Median over interior samples of (median se) / (std of the estimates over draws), with the
    window fixed (from one draw) and σ known: checks the delta method alone."""
    sigma = noise * extent(c.xyz)
    rng = np.random.default_rng(7)
    s0 = describe(Trajectory(c.t, c.xyz + rng.normal(0, sigma, c.xyz.shape)), noise=sigma)
    kw = {"noise": sigma, "window": [2 * m + 1 for m in s0.params["half_widths"]],
          "degree": s0.params["degrees"]}
    vals, ses = [], []
    describe_mod.BIAS_FACTOR = 0.0  # the delta method alone (the bias term is not noise)
    for _ in range(draws):
        s = describe(Trajectory(c.t, c.xyz + rng.normal(0, sigma, c.xyz.shape)), **kw)
        vals.append([getattr(s, ch) for ch in CHANNELS])
        ses.append([getattr(s, ch + "_se") for ch in CHANNELS])
    describe_mod.BIAS_FACTOR = 1.0
    vals, ses = np.array(vals), np.array(ses)
    n = len(c.t)
    out = {}
    for k, ch in enumerate(CHANNELS):
        v = vals[:, k, TRIM:n - TRIM]
        ok = np.all(np.isfinite(v), axis=0)
        ratio = np.median(ses[:, k, TRIM:n - TRIM][:, ok], axis=0) / np.std(v[:, ok], axis=0)
        out[ch] = float(np.median(ratio)) if ok.any() else float("nan")
        out[ch + "_p90"] = float(np.quantile(np.abs(np.log(ratio)), 0.9)) if ok.any() else float("nan")
    return out


def cost(n: int = 200_000, repeats: int = 3) -> tuple[float, float]:
    """CPU seconds of default describe with and without the standard errors (best of repeats)."""
    t = np.arange(n) / 100.0
    xyz = np.column_stack([np.cos(0.7 * t), np.sin(0.5 * t), 0.1 * np.sin(0.3 * t)])
    xyz += np.random.default_rng(0).normal(0, 1e-4, xyz.shape)
    tr = Trajectory(t, xyz)
    describe(tr)
    res = []
    for flag in (True, False):
        describe_mod.STANDARD_ERRORS = flag
        best = float("inf")
        for _ in range(repeats):
            c0 = time.process_time()
            describe(tr)
            best = min(best, time.process_time() - c0)
        res.append(best)
    describe_mod.STANDARD_ERRORS = True
    return res[0], res[1]


def main() -> None:
    seeds = int(os.environ.get("SEEDS", "8"))
    lines = ["# per-sample standard errors: calibration, Monte Carlo, cost", "",
             f"`python bench/bench_uncertainty.py` on {platform.machine()}, Python "
             f"{sys.version.split()[0]}, numpy {np.__version__}, one thread; load average "
             f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared machine).", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             f"{seeds} noise draws per row, pooled. Targets: 2-se share in [0.85, 0.99], "
             "median se ≤ 3 × median |error|, interior τ finite ≥ 0.90 at noise 5e-4.", "",
             "| family | N | noise × extent | channel | 2-se share | median se / median err | finite |",
             "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    verdict = []
    for name in FAMILIES:
        for n in (99, 180):
            c = family_curve(name, n)
            for noise in NOISES:
                cal = calibration(c, noise, seeds)
                for ch in CHANNELS:
                    r = cal[ch]
                    lines.append(f"| {name} | {n} | {noise:g} | {ch} | {r['share2']:.3f} | "
                                 f"{r['se_over_err']:.2f} | {r['finite']:.3f} |")
                    if ch in ("kappa", "tau"):
                        ok = 0.85 <= r["share2"] <= 0.99 and r["se_over_err"] <= 3
                        if ch == "tau" and noise == 5e-4:
                            ok &= r["finite"] >= 0.90
                        verdict.append(ok)
                print(name, n, noise, {k: round(v["share2"], 3) for k, v in cal.items()}, flush=True)
    lines += ["", f"κ and τ rows meeting every target: {sum(verdict)} of {len(verdict)} "
              f"(κ {sum(verdict[0::2])} of {len(verdict) // 2}, τ {sum(verdict[1::2])} of "
              f"{len(verdict) // 2}).", ""]
    lines += ["## Monte Carlo check of the delta method", "",
              "Window fixed from one draw, σ known, bias term off, 200 draws; per interior sample "
              "the median se "
              "over the draws divided by the standard deviation of the estimates; the table gives "
              "the median over samples and the 90th percentile of |log ratio|.", "",
              "| family | N | noise | κ | τ | κ_s | τ_s | 90 % |log ratio| κ, τ |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for name in ("wave", "twist"):
        for noise in NOISES:
            mc = monte_carlo(family_curve(name, 180), noise, 200)
            lines.append(f"| {name} | 180 | {noise:g} | {mc['kappa']:.3f} | {mc['tau']:.3f} | "
                         f"{mc['kappa_s']:.3f} | {mc['tau_s']:.3f} | "
                         f"{mc['kappa_p90']:.2f}, {mc['tau_p90']:.2f} |")
    with_se, without = cost()
    lines += ["", "## Cost", "",
              f"Default `describe` of a 200 000-sample noisy curve, CPU s (best of 3): with standard "
              f"errors {with_se:.3f}, without {without:.3f}: +{100 * (with_se / without - 1):.0f} % "
              "(target ≤ 20 %).", ""]
    out = Path(__file__).with_name("results") / "uncertainty.md"
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
