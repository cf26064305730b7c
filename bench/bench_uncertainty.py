"""Are the per-sample standard errors honest? Calibration on held-out curves, Monte Carlo.

Held-out curve families (not used to develop the estimators): exact Frenet–Serret ODE curves
(scipy DOP853 from chosen κ(s), τ(s), ``signature.curves.frenet_serret_curve``) traversed with a
pure minimum-jerk speed profile (β = 1: zero speed at both ends, like a hand), 99 and 180
samples, Gaussian position noise 5e-4 and 2e-3 × extent, default ``describe``. Interior = all
but 5 samples at each end. Per family × noise × channel: the share of interior samples whose
estimate is within 2 se of the truth (among finite estimates; target 0.85–0.99), the ratio
median se / median |error| (target ≤ 3), and the share of interior samples with a finite value.

Run: ``python bench/bench_uncertainty.py`` (writes bench/results/uncertainty.md; ~10 min;
``SEEDS`` noise draws per calibration row, default 32 (8 before session 13: too few, one row's
median se / median error moved by ±0.3 with the draws); ``ACCURACY_SEEDS`` per accuracy row,
default 128). The cost of the standard errors is measured by
bench/bench_describe_speed.py (``--se-only``).
"""

from __future__ import annotations

import os
import platform
import sys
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


OTHER_FAMILIES = {
    "ramp": (_prof(lambda s: 0.3 + 0.1 * s, lambda s: np.full_like(s, 0.1)),
             _prof(lambda s: 0.8 - 0.12 * s, lambda s: np.full_like(s, -0.12)), 12.0),
    "pulse": (_prof(lambda s: 1 + 0.5 * np.cos(1.1 * s), lambda s: -0.55 * np.sin(1.1 * s)),
              _prof(lambda s: 0.2 + 0.3 * np.sin(0.8 * s), lambda s: 0.24 * np.cos(0.8 * s)), 14.0),
    "decay": (_prof(lambda s: 0.3 + 2 * np.exp(-s / 4), lambda s: -0.5 * np.exp(-s / 4)),
              _prof(lambda s: 0.6 * np.exp(-s / 6), lambda s: -0.1 * np.exp(-s / 6)), 12.0),
    "sharp": (_prof(lambda s: 0.6 + 1.5 * np.exp(-(((s - 4) / 0.8) ** 2)),
                    lambda s: -4.6875 * (s - 4) * np.exp(-(((s - 4) / 0.8) ** 2))),
              _prof(lambda s: np.full_like(s, 0.4), lambda s: np.zeros_like(s)), 9.0),
}
"""Families built after the calibration fix to check it is not tuned to :data:`FAMILIES`:
other κ(s), τ(s), lengths, and per case its own N and timing β (:data:`OTHER_CASES`)."""
OTHER_CASES = ((60, 1.0), (120, 0.6), (250, 1.0), (400, 0.8))
DIP = (_prof(lambda s: 0.02 + 0.9 * np.sin(0.3 * s) ** 2, lambda s: 0.27 * np.sin(0.6 * s)),
       _prof(lambda s: 0.3 + 0.2 * np.cos(0.4 * s), lambda s: -0.08 * np.sin(0.4 * s)), 11.0)
"""A curve whose κ dips to 0.02 (nearly straight): where the delta method for τ breaks."""


def family_curve(name: str, n: int, beta: float = 1.0) -> curves.CurveTruth:
    kap, tau, length = {**FAMILIES, **OTHER_FAMILIES, "dip": DIP}[name]
    return curves.frenet_serret_curve(kap, tau, length, n=n, duration=3.0, beta=beta)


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
        if ch == "tau":  # by how well the osculating plane is determined: κ's relative se
            rel = (np.median(ses[:, 0, TRIM:n - TRIM], axis=0) / np.abs(c.kappa[TRIM:n - TRIM]))[ok]
            out["tau_by_rel_kappa_se"] = [
                (float(np.median(ratio[(rel >= lo) & (rel < hi)])) if np.any((rel >= lo) & (rel < hi))
                 else float("nan"), int(np.count_nonzero((rel >= lo) & (rel < hi))))
                for lo, hi in REL_BINS]
    return out


ACCURACY_TARGETS = {0.0: (1e-3, 1e-3, 1e-2, 1e-2), 5e-4: (1.5e-2, 3e-2, None, None)}
"""Issue 13's accuracy figures that must still hold, per noise level × extent: κ, τ (relative to
K) and κ_s, τ_s (relative to K²); None: no target."""


def accuracy_draws(c: curves.CurveTruth, noise: float, seeds: int) -> dict[str, np.ndarray]:
    """Per channel: (draws,) the median interior |error| of each noise draw (seeds 1000, 1001,
    ...), relative to K = max|κ|, |τ| of the truth (κ_s, τ_s: to K²); one draw when ``noise``
    is 0."""
    sigma = noise * extent(c.xyz)
    n = len(c.t)
    inner = slice(TRIM, n - TRIM)
    k = max(float(np.max(np.abs(c.kappa))), float(np.max(np.abs(c.tau))))
    scale = {"kappa": k, "tau": k, "kappa_s": k * k, "tau_s": k * k}
    meds: dict[str, list[float]] = {ch: [] for ch in CHANNELS}
    for seed in range(seeds if noise > 0 else 1):
        rng = np.random.default_rng(1000 + seed)
        sig = describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)))
        for ch in CHANNELS:
            err = np.abs(getattr(sig, ch)[inner] - getattr(c, ch)[inner]) / scale[ch]
            meds[ch].append(float(np.nanmedian(err)))
    return {ch: np.array(v) for ch, v in meds.items()}


def median_scatter(per_draw: np.ndarray, resamples: int = 2000) -> float:
    """The scatter of the median over draws: the standard deviation of the median of
    ``resamples`` bootstrap resamples of the (draws,) values (a fixed generator: reproducible)."""
    rng = np.random.default_rng(0)
    k = per_draw.size
    return float(np.std(np.median(per_draw[rng.integers(0, k, (resamples, k))], axis=1)))


def accuracy(c: curves.CurveTruth, noise: float, seeds: int) -> dict[str, float]:
    """Per channel: the median over noise draws of :func:`accuracy_draws`."""
    return {ch: float(np.median(v)) for ch, v in accuracy_draws(c, noise, seeds).items()}


def _accuracy_rows(seeds: int, cases: list[tuple[str, int, float]]) -> tuple[list[str], int, int]:
    """Table rows of :func:`accuracy` for the (family, N, timing β) ``cases`` at noise 0, 5e-4,
    2e-3, with the scatter of the τ median (:func:`median_scatter`); and how many of the targeted
    figures (:data:`ACCURACY_TARGETS`) hold, of how many."""
    rows, met, total = [], 0, 0
    for name, n, beta in cases:
        c = family_curve(name, n, beta)
        size = f"{n}" if beta == 1.0 else f"{n}, {beta:g}"
        for noise in (0.0, *NOISES):
            draws = accuracy_draws(c, noise, seeds)
            acc = {ch: float(np.median(v)) for ch, v in draws.items()}
            targets = ACCURACY_TARGETS.get(noise, (None,) * 4)
            cells = []
            for ch, tgt in zip(CHANNELS, targets, strict=True):
                ok = tgt is None or acc[ch] <= tgt
                met += int(tgt is not None and ok)
                total += int(tgt is not None)
                cells.append(f"{acc[ch]:.2e}" + ("" if ok else " (over)"))
            spread = f"{median_scatter(draws['tau']):.1e}" if noise > 0 else "–"
            rows.append(f"| {name} | {size} | {noise:g} | " + " | ".join(cells) + f" | {spread} |")
            print(name, n, beta, noise, f"tau {acc['tau']:.3e} +- {spread}", flush=True)
    return rows, met, total


REL_BINS = ((0.0, 0.05), (0.05, 0.2), (0.2, 0.5), (0.5, np.inf))
"""Bins of κ's relative standard error for the Monte Carlo breakdown of τ."""


def accuracy_seeds() -> int:
    """Noise draws of the accuracy tables (``ACCURACY_SEEDS``, default 128: the τ median's scatter
    on bump N = 180 is then about a quarter of its distance to the 3e-2 target)."""
    return int(os.environ.get("ACCURACY_SEEDS", "128"))


def _calibration_rows(lines: list[str], cases: list[tuple[str, int, float]], seeds: int,
                      channels: tuple[str, ...]) -> list[bool]:
    """Append one table row per case × noise × channel; return per κ/τ row whether it meets
    every target."""
    verdict = []
    for name, n, beta in cases:
        c = family_curve(name, n, beta)
        for noise in NOISES:
            cal = calibration(c, noise, seeds)
            for ch in channels:
                r = cal[ch]
                size = f"{n}" if beta == 1.0 else f"{n}, {beta:g}"
                lines.append(f"| {name} | {size} | {noise:g} | {ch} | {r['share2']:.3f} | "
                             f"{r['se_over_err']:.2f} | {r['finite']:.3f} |")
                if ch in ("kappa", "tau"):
                    ok = 0.85 <= r["share2"] <= 0.99 and r["se_over_err"] <= 3
                    if ch == "tau" and noise == 5e-4:
                        ok &= r["finite"] >= 0.90
                    verdict.append(ok)
            print(name, n, beta, noise, {k: round(v["share2"], 3) for k, v in cal.items()}, flush=True)
    return verdict


def _verdict_line(verdict: list[bool]) -> str:
    return (f"κ and τ rows meeting every target: {sum(verdict)} of {len(verdict)} "
            f"(κ {sum(verdict[0::2])} of {len(verdict) // 2}, τ {sum(verdict[1::2])} of "
            f"{len(verdict) // 2}).")


def main() -> None:
    seeds = int(os.environ.get("SEEDS", "32"))
    lines = ["# per-sample standard errors: calibration, Monte Carlo, cost", "",
             f"`python bench/bench_uncertainty.py` on {platform.machine()}, Python "
             f"{sys.version.split()[0]}, numpy {np.__version__}, one thread; load average "
             f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared machine).", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             f"{seeds} noise draws per row, pooled. Targets: 2-se share in [0.85, 0.99], "
             "median se ≤ 3 × median |error|, interior τ finite ≥ 0.90 at noise 5e-4.", "",
             "| family | N | noise × extent | channel | 2-se share | median se / median err | finite |",
             "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    verdict = _calibration_rows(lines, [(name, n, 1.0) for name in FAMILIES for n in (99, 180)],
                                seeds, CHANNELS)
    lines += ["", _verdict_line(verdict), "",
              "## Other families (built to check the model is not tuned to the four above)", "",
              "ramp κ = 0.3 + 0.1s, τ = 0.8 − 0.12s; pulse κ = 1 + 0.5 cos 1.1s, τ = 0.2 + 0.3 sin "
              "0.8s; decay κ = 0.3 + 2e^(−s/4), τ = 0.6e^(−s/6); sharp κ = 0.6 + 1.5e^(−((s−4)/0.8)²), "
              "τ = 0.4; each at (N, timing β) = " + ", ".join(f"({n}, {b:g})" for n, b in OTHER_CASES)
              + f" (β < 1: the hand does not stop at the ends); {max(2, seeds * 3 // 4)} draws "
              "per row; κ and τ only.", "",
              "| family | N, β | noise × extent | channel | 2-se share | median se / median err "
              "| finite |", "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    verdict = _calibration_rows(lines, [(name, n, b) for name in OTHER_FAMILIES for n, b in OTHER_CASES],
                                max(2, seeds * 3 // 4), ("kappa", "tau"))
    lines += ["", _verdict_line(verdict), ""]
    acc_seeds = accuracy_seeds()
    acc_rows, met, total = _accuracy_rows(acc_seeds, [(name, n, 1.0) for name in FAMILIES for n in (99, 180)])
    lines += ["## Accuracy on the same held-out families (the estimates themselves)", "",
              "Median over the noise draws of the median interior |error| (5 samples trimmed at "
              "each end), relative to K = max |κ|, |τ| of the truth (κ_s, τ_s: to K²); default "
              f"`describe`; one draw noise-free, {acc_seeds} draws otherwise (seeds 1000, 1001, ...; "
              "bench_tau_error's describe column uses the same draws); 'τ scatter': the standard "
              "deviation of the τ median over bootstrap resamples of the draws. Targets (issue 13: the "
              "earlier figures must still hold): noise-free κ, τ ≤ 1e-3 and κ_s, τ_s ≤ 1e-2; "
              "noise 5e-4 × extent κ ≤ 1.5e-2, τ ≤ 3e-2; (over) marks a figure above its target. "
              "Where the τ misses come from: bench/results/tau_error.md.", "",
              "| family | N | noise × extent | κ | τ | κ_s | τ_s | τ scatter |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
              *acc_rows, "", f"Targeted figures that hold: {met} of {total}.", ""]
    other_seeds = acc_seeds
    acc_rows, met, total = _accuracy_rows(other_seeds, [(name, n, b) for name in OTHER_FAMILIES
                                                        for n, b in OTHER_CASES])
    lines += ["## Accuracy on the other families", "",
              f"The same figures and targets on the families and (N, β) cases above; {other_seeds} "
              "draws per noisy row.", "",
              "| family | N, β | noise × extent | κ | τ | κ_s | τ_s | τ scatter |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
              *acc_rows, "", f"Targeted figures that hold: {met} of {total}.", ""]
    lines += ["## Monte Carlo check of the delta method", "",
              "Window fixed from one draw, σ known, bias term off, 200 draws; per interior sample "
              "the median se "
              "over the draws divided by the standard deviation of the estimates; the table gives "
              "the median over samples and the 90th percentile of |log ratio|.", "",
              "| family | N | noise | κ | τ | κ_s | τ_s | 90 % |log ratio| κ, τ |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    bins = []
    for name in ("wave", "twist", "dip"):
        for noise in NOISES:
            mc = monte_carlo(family_curve(name, 180), noise, 200)
            lines.append(f"| {name} | 180 | {noise:g} | {mc['kappa']:.3f} | {mc['tau']:.3f} | "
                         f"{mc['kappa_s']:.3f} | {mc['tau_s']:.3f} | "
                         f"{mc['kappa_p90']:.2f}, {mc['tau_p90']:.2f} |")
            bins.append((name, noise, mc["tau_by_rel_kappa_se"]))
    lines += ["", "Where it breaks: the τ ratio (median se / std over the draws) by κ's relative "
              "standard error se(κ)/κ (how well the osculating plane is determined; dip: κ falls "
              "to 0.02); median ratio (number of interior samples).", "",
              "| family | noise | " + " | ".join(
                  f"se(κ)/κ {lo:g}–{hi:g}" if np.isfinite(hi) else f"se(κ)/κ ≥ {lo:g}"
                  for lo, hi in REL_BINS) + " |", "| --- | ---: |" + " ---: |" * len(REL_BINS)]
    for name, noise, by in bins:
        lines.append(f"| {name} | {noise:g} | " + " | ".join(
            f"{r:.2f} ({k})" if k else "–" for r, k in by) + " |")
    lines += ["", "## Cost", "",
              "The cost of the standard errors is measured in bench/results/describe_speed.md "
              "(`python bench/bench_describe_speed.py --se-only`: with and without them, the calls "
              "alternating, N = 200 … 10⁶, uniform and jittered times).", ""]
    out = Path(__file__).with_name("results") / "uncertainty.md"
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
