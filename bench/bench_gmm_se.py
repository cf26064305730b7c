"""Do the standard errors help GMM class models? (fit_class_model(se_weighting=True))

Compares the class-model likelihood classifier (``signature.classes.classify.classify_likelihood``)
with and without ``se_weighting`` (extreme-deconvolution fit, rows scored with their errors;
docs/matching.md). Synthetic: the noisy Frenet–ODE classes of ``bench/bench_se_weighting.py``
(6 classes, 99 samples, pure minimum-jerk timing), per class 6 training and 8 query draws,
default ``describe``, noise 5e-4 and 2e-3 × extent. Real: MSR Action3D right hand s01–s03 →
s04–s06 (20 classes) and Auslan andrew, john → adam on ``AUSLAN_CLASSES`` random classes, described
as in ``bench/class_experiments.py`` (``DESCRIBE``). Reported: accuracy and the median margin
(own-class minus best other-class mean log-density per row; > 0 is a correct decision).
Run: ``python bench/bench_gmm_se.py`` (writes bench/results/gmm_se.md; ~3 min CPU).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_se_weighting import KAPPA0, TAU0, _curve, results_header
from trajsig.signature.classes import fit_class_models
from trajsig.signature.classes.classify import class_log_likelihoods
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory

TRAIN, QUERIES = 6, 8
AUSLAN_CLASSES = 10


def score(train, train_labels, queries, query_labels) -> dict[bool, tuple[float, float, float]]:
    """Per se_weighting flag: accuracy, median margin, fit seconds (CPU)."""
    out = {}
    for flag in (False, True):
        c0 = time.process_time()
        models = fit_class_models(train, train_labels, se_weighting=flag, keep_templates=False)
        fit_s = time.process_time() - c0
        ok, margins = 0, []
        for q, lab in zip(queries, query_labels, strict=True):
            ll = class_log_likelihoods(q, models)
            best_other = max(v for k, v in ll.items() if k != lab)
            margins.append(ll[lab] - best_other)
            ok += int(margins[-1] > 0)
        out[flag] = (ok / len(queries), float(np.median(margins)), fit_s)
    return out


def synthetic(noise: float):
    rng = np.random.default_rng(int(noise * 1e6) + 1)
    tr, trl, qs, qsl = [], [], [], []
    for label, (k0, t0) in enumerate((k, t) for k in KAPPA0 for t in TAU0):
        c = _curve(k0, t0)
        sigma = noise * extent(c.xyz)
        sigs = [describe(Trajectory(c.t, c.xyz + rng.normal(0.0, sigma, c.xyz.shape)))
                for _ in range(TRAIN + QUERIES)]
        tr += sigs[:TRAIN]
        trl += [str(label)] * TRAIN
        qs += sigs[TRAIN:]
        qsl += [str(label)] * QUERIES
    return score(tr, trl, qs, qsl)


def real(kind: str):
    from class_experiments import DESCRIBE
    from recog_common import data_missing, load, test_split
    from trajsig.signature.classes.classify import describe_for_class
    from trajsig.signature.estimation.options import DescribeOptions

    if data_missing():
        return None
    entries, recs = load(kind, AUSLAN_CLASSES if kind == "auslan" else None)
    train, test = test_split(kind, entries)
    opts = DescribeOptions.from_json(DESCRIBE[kind])
    sigs = {}
    for i in (*train, *test):
        try:
            sigs[i] = describe_for_class(Trajectory(recs[i].t, recs[i].xyz), opts)
        except ValueError:
            continue
    tr = [i for i in train if i in sigs]
    te = [i for i in test if i in sigs]
    res = score([sigs[i] for i in tr], [entries[i].label for i in tr], [sigs[i] for i in te],
                [entries[i].label for i in te])
    return res, len(tr), len(te), len(test) - len(te)


def main() -> None:
    c0, w0 = time.process_time(), time.perf_counter()
    lines = [*results_header("standard errors in GMM class models", "bench_gmm_se.py", __doc__),
             "| data | se_weighting | accuracy | median margin | fit CPU s |",
             "| --- | --- | ---: | ---: | ---: |"]
    for noise in (5e-4, 2e-3):
        res = synthetic(noise)
        lines += [f"| synthetic, noise {noise:g} | {flag} | {a:.3f} | {m:.2f} | {f:.1f} |"
                  for flag, (a, m, f) in res.items()]
        print(noise, res, flush=True)
    for kind in ("msr", "auslan"):
        out = real(kind)
        if out is None:
            lines.append(f"| {kind} | (data missing) | | | |")
            continue
        res, n_tr, n_te, n_fail = out
        name = (f"{kind} ({n_tr} train / {n_te} test" + (f", {n_fail} not describable" if n_fail else "")
                + (f", {AUSLAN_CLASSES} classes" if kind == "auslan" else ", 20 classes") + ")")
        lines += [f"| {name} | {flag} | {a:.3f} | {m:.2f} | {f:.1f} |" for flag, (a, m, f) in res.items()]
        print(kind, res, flush=True)
    lines += ["", f"CPU {time.process_time() - c0:.1f} s, wall {time.perf_counter() - w0:.1f} s.", ""]
    out = Path(__file__).with_name("results") / "gmm_se.md"
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
