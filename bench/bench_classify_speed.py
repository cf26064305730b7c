"""Classification speed on the real Auslan recordings (issue 16: ≈ 3,200 templates, every
recording a query, ≤ 60 s on this machine), with the results checked against brute force.

Writes ``bench/results/classify_speed.md``. Run: ``python bench/bench_classify_speed.py``
(``--workers 1`` for one thread; ``--check N`` brute-force checks on N queries per case).

Data: UCI "Australian Sign Language signs" (M. W. Kadous, PowerGlove; UCI KDD archive), read
from the shared data with the importers' readers (``bench/recog_common.load``). The classifier
is the one ``trajsig learn`` builds with no flags (``MotionClassifier``, default spec: positions
in the gravity frame, rotation about the vertical fitted per pair, 32 arc-length samples, 10 %
band). Cases:

- *all → all*: every recording is a template and a query (the issue's sizes; each query's own
  recording is among the templates, which the lower bounds find at once);
- *andrew + john → adam*: the unseen-signer split of ``bench/recognition.py`` (every query new).

The search is exact: for ``--check`` queries per case the nearest template by the rotation-aligned
distance against *every* template (``aligned_distance``, no bounds) must be the one found, at the
same distance. Times are wall and CPU (``time.process_time``, all threads) of the matching loop
(features of each query included, templates built once beforehand).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from recog_common import load, test_split  # noqa: E402


def brute_force(clf, rec) -> np.ndarray:
    """ū of the query against every template by rotation-aligned DTW (no bounds, no pruning)."""
    from trajsig.signature.matching.rotation_dtw import aligned_distance

    q = clf.features(rec)
    win = max(1, round(clf.window * q.shape[0])) if clf.window < 1.0 else None
    feats = clf.templates.features
    out = np.empty(len(feats))
    for k in range(len(feats)):
        t = feats.template(k)
        u = aligned_distance(q, t, clf.alignment, window=win, weights=clf.spec.weights())
        out[k] = 2.0 * u / (q.shape[0] + t.shape[0])
    return out


def run_case(name, recs, labels, train, test, workers, n_check, rng):
    from trajsig.signature.classes.motion_classifier import MotionClassifier

    from trajsig.parallel import parallel_map

    t0 = time.perf_counter()
    clf = MotionClassifier.fit([recs[i] for i in train], [labels[i] for i in train],
                               [str(i) for i in train])
    build = time.perf_counter() - t0
    queries = [recs[i] for i in test]
    clf.classify(queries[0])  # compile / load the kernels outside the timing
    w0, c0 = time.perf_counter(), time.process_time()
    preds = [p for p, _ in parallel_map(clf.classify, queries, workers)]
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    acc = float(np.mean([p.label == labels[i] for p, i in zip(preds, test, strict=True)]))
    checked = 0
    for qi in rng.choice(len(test), size=min(n_check, len(test)), replace=False):
        d = brute_force(clf, queries[qi])
        p = preds[qi]
        found = clf.names.index(p.neighbour)
        # the same distance as the brute-force minimum, found at a template that attains it
        assert p.score == d.min() == d[found], (name, qi, p.score, d.min(), d[found])
        checked += 1
    return dict(name=name, n_templates=len(train), n_queries=len(test), build=build, wall=wall,
                cpu=cpu, acc=acc, checked=checked)


CLI_HEADING = "## `trajsig classify` end to end (CLI)"
"""The results file's hand-written section (CLI runs with /usr/bin/time): kept on every re-run."""


def _cli_section(dest: Path) -> list[str]:
    """The lines of ``dest`` from :data:`CLI_HEADING` on (none if absent)."""
    if not dest.exists():
        return []
    text = dest.read_text(encoding="utf-8")
    return text[text.index(CLI_HEADING):].splitlines() if CLI_HEADING in text else []


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=None, help="threads (default: one per core)")
    ap.add_argument("--check", type=int, default=10, help="brute-force checks per case")
    args = ap.parse_args()
    from trajsig.parallel import usable_cores

    entries, recs = load("auslan")
    labels = [e.label for e in entries]
    rng = np.random.default_rng(0)
    every = list(range(len(recs)))
    tr, te = test_split("auslan", entries)
    rows = [run_case("all → all", recs, labels, every, every, args.workers, args.check, rng),
            run_case("andrew + john → adam", recs, labels, tr, te, args.workers, args.check, rng)]
    workers = args.workers or usable_cores()
    flag = "" if args.workers is None else f" --workers {args.workers}"
    out = [
        "# Classification speed: real Auslan recordings",
        "",
        f"`python bench/bench_classify_speed.py{flag}` — "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, {workers} thread(s). Data: UCI "
        "Australian Sign Language signs (Kadous; UCI KDD archive), all 95 signs. Classifier: the "
        "`trajsig learn` default (positions, rotation about the vertical fitted per pair, 10 % band).",
        "",
        "| case | templates | queries | wall (s) | CPU (s) | ms per query (wall) | accuracy | "
        "brute-force checks |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        out.append(f"| {r['name']} | {r['n_templates']} | {r['n_queries']} | {r['wall']:.1f} | "
                   f"{r['cpu']:.1f} | {1e3 * r['wall'] / r['n_queries']:.2f} | {r['acc']:.3f} | "
                   f"{r['checked']} identical |")
    load_avg = ", ".join(f"{x:.1f}" for x in __import__("os").getloadavg())
    out += ["", f"Load average at the end: {load_avg} (2 cores shared with other jobs; CPU time is "
            "the steadier figure). Template building (features + packing) is outside the timing.", ""]
    dest = ROOT / "bench" / "results" / "classify_speed.md"
    out += _cli_section(dest)
    dest.write_text("\n".join(out), encoding="utf-8")
    print("\n".join(out))


if __name__ == "__main__":
    main()
