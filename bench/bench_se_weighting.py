"""Does inverse-variance channel weighting help signature matching? (compare_signatures(se_weights=True))

Classes: exact Frenet–Serret ODE curves (``signature.curves.frenet_serret_curve``) with
κ(s) = κ0 + 0.4 sin(0.6 s), τ(s) = τ0 + 0.25 sin(0.9 s), κ0 ∈ {0.7, 0.9}, τ0 ∈ {−0.15, 0, 0.15}
(6 classes, length 11, 99 samples, pure minimum-jerk timing: stops at both ends), Gaussian
position noise 5e-4 and 2e-3 × extent, default ``describe``. Per class 3 noisy templates and 8
noisy queries (independent draws); 1-nearest-neighbour by the default DTW distance
(``normalized``) with and without the weighting. Reported: accuracy, and the median margin
(nearest other-class distance / nearest same-class distance; > 1 is a correct decision, larger
is safer).

Real data: MSR Action3D right hand, subjects s01–s03 → s04–s06 (``bench/recog_common.py``),
every ``EVERY``-th test recording, default ``describe`` of each recording, the same 1-NN with
each mode. Run: ``python bench/bench_se_weighting.py`` (writes bench/results/se_weighting.md).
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
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.matching.compare import compare_signatures
from trajsig.signature.trajectory import Trajectory

KAPPA0 = (0.7, 0.9)
TAU0 = (-0.15, 0.0, 0.15)
TEMPLATES, QUERIES = 3, 8
MODES = {"none (default)": {}, "inverse-variance channel weights": {"se_weights": True},
         **{f"mask se > {r:g} × spread": {"se_mask": r} for r in (0.25, 0.5, 1.0, 2.0)}}


def _curve(k0: float, t0: float) -> curves.CurveTruth:
    return curves.frenet_serret_curve(
        lambda s: (k0 + 0.4 * np.sin(0.6 * s), 0.24 * np.cos(0.6 * s)),
        lambda s: (t0 + 0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)),
        11.0, n=99, duration=3.0, beta=1.0)


def run(noise: float) -> dict[str, tuple[float, float]]:
    rng = np.random.default_rng(int(noise * 1e6))
    templates, queries = [], []
    for label, (k0, t0) in enumerate((k, t) for k in KAPPA0 for t in TAU0):
        c = _curve(k0, t0)
        sigma = noise * extent(c.xyz)
        sigs = [describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)))
                for _ in range(TEMPLATES + QUERIES)]
        templates += [(label, s) for s in sigs[:TEMPLATES]]
        queries += [(label, s) for s in sigs[TEMPLATES:]]
    out = {}
    for mode in MODES:
        correct, margins = 0, []
        for label, q in queries:
            d = np.array([compare_signatures(q, t, return_path=False, **MODES[mode]).normalized
                          for _, t in templates])
            labels = np.array([lab for lab, _ in templates])
            correct += int(labels[np.argmin(d)] == label)
            margins.append(d[labels != label].min() / d[labels == label].min())
        out[mode] = (correct / len(queries), float(np.median(margins)))
    return out


EVERY = 4
REAL_MODES = ("none (default)", "mask se > 0.25 × spread", "mask se > 0.5 × spread", "mask se > 1 × spread")


def real_msr() -> dict[str, tuple[float, int]] | None:
    """1-NN accuracy on MSR (module docstring) per mode, and the number of queries."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from recog_common import data_missing, load, test_split
    from trajsig.signature.errors import InputError

    if data_missing():
        return None
    entries, recs = load("msr")
    train, test = test_split("msr", entries)
    sigs = {}
    for i in (*train, *test[::EVERY]):
        try:
            sigs[i] = describe(Trajectory(recs[i].t, recs[i].xyz))
        except InputError:
            continue
    tr = [i for i in train if i in sigs]
    out = {}
    for mode in REAL_MODES:
        correct = n = 0
        for q in (i for i in test[::EVERY] if i in sigs):
            d = []
            for i in tr:
                try:
                    r = compare_signatures(sigs[q], sigs[i], return_path=False, **MODES[mode])
                    d.append(r.normalized)
                except InputError:
                    d.append(np.inf)
            correct += int(entries[tr[int(np.argmin(d))]].label == entries[q].label)
            n += 1
        out[mode] = (correct / n, n)
        print(mode, out[mode], flush=True)
    return out


def results_header(title: str, script: str, doc: str) -> list[str]:
    """The first lines of a results file: title, command, machine and load, the docstring's
    second paragraph."""
    return [f"# {title}", "",
            f"`python bench/{script}` on {platform.machine()}, Python {sys.version.split()[0]}, "
            f"numpy {np.__version__}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} "
            "cores (shared machine).", "",
            doc.split("\n\n")[1].replace("\n", " "), ""]


def main() -> None:
    c0, w0 = time.process_time(), time.perf_counter()
    lines = [*results_header("inverse-variance channel weighting in signature matching",
                             "bench_se_weighting.py", __doc__),
             "| noise × extent | weighting | 1-NN accuracy | median margin |",
             "| ---: | --- | ---: | ---: |"]
    for noise in (5e-4, 2e-3):
        res = run(noise)
        for mode, (acc, margin) in res.items():
            lines.append(f"| {noise:g} | {mode} | "
                         f"{acc:.3f} | {margin:.3f} |")
        print(noise, res, flush=True)
    real = real_msr()
    lines += ["", "MSR Action3D (real), s01–s03 → s04–s06, right hand:", "",
              "| weighting | 1-NN accuracy | queries |", "| --- | ---: | ---: |"]
    if real is None:
        lines.append("| (data missing) | | |")
    else:
        lines += [f"| {mode} | {acc:.3f} | {n} |" for mode, (acc, n) in real.items()]
    lines += ["", f"CPU {time.process_time() - c0:.1f} s, wall {time.perf_counter() - w0:.1f} s.", ""]
    out = Path(__file__).with_name("results") / "se_weighting.md"
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
