"""Why noisy τ misses its accuracy target on some held-out families: where the error comes from.

Per family of bench_uncertainty (FAMILIES at N = 99, 180; OTHER_FAMILIES at their (N, β)),
noise 5e-4 × extent, default ``describe``: the median interior |τ error| / K (K = max|κ|, |τ|;
5 samples trimmed at each end; median over the draws), split by source with the windows that
``describe`` chose, recomputing τ = (r′×r″)·r‴_τ / |r′×r″|² from local fits of the clean and
the noisy positions (:func:`polyfit.fit_columns`, the chosen interior and edge windows; the
curvature edge refit and describe's precision-weighted τ smoothing (tau_smoothing) are left out,
so "noisy, refit" — the τ before the smoothing — is the reference for the split; "describe" is
the delivered, smoothed τ):

- *clean*: every fit of the clean curve (the fits' bias alone);
- *r‴ noise*: r′, r″ of the clean curve, τ's r‴ of the noisy one;
- *r′, r″ noise*: the reverse;
- *best fixed r‴*: the single (m, p) of τ's r‴ (m 3–35, p 4–8) with the least median error,
  chosen with the truth (an oracle: no rule can beat it with one window for τ's r‴);
- *bias share*: per interior sample, bias² / (bias² + variance) of the delivered τ over the
  draws; its median over the samples whose RMS error ranks 40–60 % (those that set the median);
- *slow / fast*: the median |error| over the interior samples slower / faster than the median
  speed;
- *per-sample r‴*: a candidate rule, not in ``describe``: τ's r‴ window chosen per sample among
  (m₀, p₀), (1.4 m₀, p₀), (2 m₀, p₀) ((m₀, p₀) the chosen one; the longer ones only where their
  reference window is centred) by the local MSE along B: σ̂²‖w‖² plus the squared bias, the
  mean of (B·(fit − reference of degree p + 2))² − σ̂²‖w − w_ref‖² over ± m/2 samples;
- *B from 1.2 m₂*: τ = (B_L·r‴_τ)/|r′×r″| with the binormal B_L of r′ × r″_L, r″_L the chosen
  r″ fit on a 1.2× wider window (the plane's tilt from a smoother r″, κ's r″ unchanged; not in
  ``describe``);
- *σ̂ × 1.2 in the rule*: κ and τ of ``describe`` when the window rule is given 1.2 σ̂ (every
  window longer; the κ column shows what that costs κ).

Run: ``python bench/bench_tau_error.py`` (writes bench/results/tau_error.md; about 2–3 min;
``SEEDS`` draws per row, default 6; the delivered τ also over ``ACCURACY_SEEDS`` draws, default
128, the draws of bench_uncertainty's accuracy table).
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
sys.path.insert(0, str(Path(__file__).parent))

from bench_uncertainty import (
    FAMILIES,
    OTHER_CASES,
    OTHER_FAMILIES,
    TRIM,
    accuracy_draws,
    accuracy_seeds,
    family_curve,
    median_scatter,
)
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import MAX_DERIV, fit_columns, uniform_weights
from trajsig.signature.trajectory import Trajectory

NOISE = 5e-4
SWEEP = tuple((m, p) for p in range(4, 9) for m in range(3, 36) if 2 * m >= p + 2)
LADDER = (1.0, 1.4, 2.0)
"""Half-widths of the per-sample candidate rule, relative to the chosen τ window."""


def tau_from(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray) -> np.ndarray:
    """(N,) τ = (r′×r″)·r‴ / |r′×r″|² from (N, 3) derivative columns."""
    c = np.cross(d1, d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.einsum("ij,ij->i", c, d3) / np.einsum("ij,ij->i", c, c)


def _spec(params: dict, j: int, tau: bool = False) -> tuple[int, int, int, int, int]:
    """The (m, p, j, m_e, p_e) fit spec of order ``j`` (τ's own r‴ with ``tau``) that describe used."""
    m, p = (params["tau_half_width"], params["tau_degree"]) if tau else (
        params["half_widths"][j], params["degrees"][j])
    return (int(m), int(p), j, int(params["edge_half_widths"][j]), int(params["edge_degrees"][j]))


def local_mean(v: np.ndarray, r: int) -> np.ndarray:
    """(N,) mean of v (N,) over the samples i − r .. i + r that exist."""
    c = np.concatenate([[0.0], np.cumsum(v)])
    i = np.arange(v.size)
    lo, hi = np.clip(i - r, 0, v.size), np.clip(i + r + 1, 0, v.size)
    return (c[hi] - c[lo]) / (hi - lo)


def per_sample_tau(t: np.ndarray, xyz: np.ndarray, d1: np.ndarray, d2: np.ndarray, d3: np.ndarray,
                   m0: int, p0: int, sigma: float) -> np.ndarray:
    """(N,) τ with its r‴ window chosen per sample by the local MSE along B (module docstring);
    uniform times; ``d1``, ``d2``, ``d3`` (N, 3) the chosen fits, σ (L)."""
    n, dt = t.size, float(t[1] - t[0])
    c = np.cross(d1, d2)
    cn = np.linalg.norm(c, axis=1)
    bn = c / cn[:, None]
    best = np.einsum("ij,ij->i", bn, d3)
    best_mse = np.full(n, np.inf)
    for m in sorted({min(round(m0 * f), (n - 1) // 2 - 1) for f in LADDER}):
        mr = max(m, (p0 + 3) // 2)
        fit = fit_columns(t, xyz, [(m, p0, 3), (mr, p0 + 2, 3)])
        w = uniform_weights(m, p0, MAX_DERIV)[m][3] / (m * dt) ** 3
        wr = uniform_weights(mr, p0 + 2, MAX_DERIV)[mr][3] / (mr * dt) ** 3
        wr[mr - m:mr + m + 1] -= w
        e = np.einsum("ij,ij->i", bn, fit[:, 0] - fit[:, 1])
        mse = np.maximum(local_mean(e**2 - sigma**2 * np.sum(wr**2), max(1, m // 2)), 0.0)
        mse += sigma**2 * np.sum(w**2)
        ok = (np.arange(n) >= mr) & (np.arange(n) < n - mr) if m != m0 else np.ones(n, dtype=bool)
        take = ok & (mse < best_mse)
        best = np.where(take, np.einsum("ij,ij->i", bn, fit[:, 0]), best)
        best_mse = np.where(take, mse, best_mse)
    with np.errstate(divide="ignore", invalid="ignore"):
        return best / cn


def _med(err: np.ndarray) -> float:
    """Median over draws of the median over samples of |err| (draws, samples)."""
    return float(np.median(np.nanmedian(np.abs(err), axis=1)))


def decompose(name: str, n: int, beta: float, seeds: int) -> dict[str, float]:
    """The figures of the module docstring for one family × (N, β)."""
    c = family_curve(name, n, beta)
    sigma = NOISE * extent(c.xyz)
    k = max(float(np.max(np.abs(c.kappa))), float(np.max(np.abs(c.tau))))
    inner = slice(TRIM, n - TRIM)
    truth = c.tau[inner]
    keys = ("describe", "refit", "clean", "r3", "r12", "per_sample", "wide_plane", "inflated", "kappa",
            "kappa_inflated")
    rows: dict[str, list[np.ndarray]] = {key: [] for key in keys}
    sweep = np.empty((len(SWEEP), seeds, n - 2 * TRIM))
    for s in range(seeds):
        xyz = c.xyz + np.random.default_rng(1000 + s).normal(0.0, sigma, c.xyz.shape)
        sig = describe(Trajectory(c.t, xyz))
        specs = [_spec(sig.params, 1), _spec(sig.params, 2), _spec(sig.params, 3, tau=True)]
        noisy, clean = fit_columns(c.t, xyz, specs), fit_columns(c.t, c.xyz, specs)
        rows["describe"].append(sig.tau[inner] - truth)
        for key, (a, b, d) in (("refit", (noisy, noisy, noisy)), ("clean", (clean, clean, clean)),
                               ("r3", (clean, clean, noisy)), ("r12", (noisy, noisy, clean))):
            rows[key].append(tau_from(a[:, 0], b[:, 1], d[:, 2])[inner] - truth)
        rows["per_sample"].append(per_sample_tau(c.t, xyz, noisy[:, 0], noisy[:, 1], noisy[:, 2],
                                                 *_spec(sig.params, 3, tau=True)[:2],
                                                 sig.params["noise_sigma"])[inner] - truth)
        m2, p2, _, me2, pe2 = _spec(sig.params, 2)
        d2 = fit_columns(c.t, xyz, [(min(round(1.2 * m2), (n - 1) // 2 - 1), p2, 2, me2, pe2)])[:, 0]
        plane = np.cross(noisy[:, 0], d2)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau_w = np.einsum("ij,ij->i", plane, noisy[:, 2]) / np.linalg.norm(plane, axis=1)
            tau_w /= np.linalg.norm(np.cross(noisy[:, 0], noisy[:, 1]), axis=1)
        rows["wide_plane"].append(tau_w[inner] - truth)
        wide = describe(Trajectory(c.t, xyz), noise=1.2 * sig.params["noise_sigma"])
        rows["inflated"].append(wide.tau[inner] - truth)
        rows["kappa"].append(sig.kappa[inner] - c.kappa[inner])
        rows["kappa_inflated"].append(wide.kappa[inner] - c.kappa[inner])
        for w, (m, p) in enumerate(SWEEP):
            if 2 * m + 1 > n:
                sweep[w, s] = np.nan
                continue
            d3 = fit_columns(c.t, xyz, [(m, p, 3)])[:, 0]
            sweep[w, s] = tau_from(noisy[:, 0], noisy[:, 1], d3)[inner] - truth
    err = {key: np.array(v) / k for key, v in rows.items()}
    out = {key: _med(e) for key, e in err.items()}
    with np.errstate(all="ignore"):
        meds = np.array([np.median(np.nanmedian(np.abs(e), axis=1)) for e in sweep / k])
    best = int(np.nanargmin(meds))
    out["best"], out["best_mp"] = float(meds[best]), SWEEP[best]
    e = err["describe"]
    bias2, var = np.nanmean(e, axis=0) ** 2, np.nanvar(e, axis=0)
    rms = np.sqrt(bias2 + var)
    lo, hi = np.nanquantile(rms, (0.4, 0.6))
    mid = (rms >= lo) & (rms <= hi)
    out["bias_share"] = float(np.median((bias2 / (bias2 + var))[mid]))
    speed = c.speed[inner]
    slow = speed < np.median(speed)
    out["slow"], out["fast"] = _med(e[:, slow]), _med(e[:, ~slow])
    out["chosen"] = (sig.params["tau_half_width"], sig.params["tau_degree"])
    return out


def main() -> None:
    seeds = int(os.environ.get("SEEDS", "6"))
    acc_seeds = accuracy_seeds()
    cases = [(f, n, 1.0) for f in FAMILIES for n in (99, 180)]
    cases += [(f, n, b) for f in OTHER_FAMILIES for n, b in OTHER_CASES]
    t0, c0 = time.perf_counter(), time.process_time()
    load0 = os.getloadavg()[0]
    lines = ["# Where the noisy τ error comes from", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "", __doc__.split("\n\n")[2], "",
             f"`python bench/bench_tau_error.py` on {platform.machine()}, Python "
             f"{sys.version.split()[0]}, numpy {np.__version__}, one thread; {seeds} draws per row "
             f"(seeds 1000, 1001, ...); 'describe, {acc_seeds} draws': the delivered τ's figure over "
             f"bench_uncertainty's {acc_seeds} accuracy draws (the same draws and numbers as its "
             "accuracy table) ± the scatter of that median (bootstrap standard deviation).", "",
             f"| family | N, β | describe, {acc_seeds} draws | describe | noisy, refit | clean | r‴ noise "
             "| r′, r″ noise | best fixed r‴ "
             "(m, p) | chosen r‴ (m, p) | bias share at the median | slow | fast | per-sample r‴ | "
             "B from 1.2 m₂ | κ: describe, σ̂ × 1.2 | τ: σ̂ × 1.2 |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
             "| ---: | ---: | ---: | ---: |"]
    for name, n, beta in cases:
        r = decompose(name, n, beta, seeds)
        many = accuracy_draws(family_curve(name, n, beta), NOISE, acc_seeds)["tau"]
        size = f"{n}" if beta == 1.0 else f"{n}, {beta:g}"
        lines.append(f"| {name} | {size} | {np.median(many):.2e} ± {median_scatter(many):.1e} | "
                     f"{r['describe']:.2e} | {r['refit']:.2e} | {r['clean']:.1e} | "
                     f"{r['r3']:.2e} | {r['r12']:.2e} | {r['best']:.2e} {r['best_mp']} | {r['chosen']} | "
                     f"{r['bias_share']:.2f} | {r['slow']:.2e} | {r['fast']:.2e} | {r['per_sample']:.2e} | "
                     f"{r['wide_plane']:.2e} | "
                     f"{r['kappa']:.2e}, {r['kappa_inflated']:.2e} | {r['inflated']:.2e} |")
        print(lines[-1], flush=True)
    lines += ["", f"Wall {time.perf_counter() - t0:.0f} s, CPU {time.process_time() - c0:.0f} s; load "
              f"average {load0:.1f} → {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared "
              "machine).", ""]
    out = Path(__file__).with_name("results") / "tau_error.md"
    out.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
