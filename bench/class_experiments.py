"""Motion-class experiments on real data (issue 7): recognition accuracy on signer/subject-
independent splits and class reproduction quality. Writes ``bench/results/class_experiments.md``.

Datasets (``../shared/data/trajectories``, see ``../shared/data/README.md``):
- Auslan PowerGlove (UCI, Kadous): train on two of the three signers, test on the third, all
  three rotations.
- MSR Action3D Real3D (Li, Zhang, Liu 2010): train on subjects 1–3, test on 4–6.

Methods: signature DTW 1-NN (``signature.classify.DTWClassifier``), class-model likelihood
(``signature.classify.classify_likelihood``), and a raw-position DTW 1-NN baseline (centred
x, y, z; same DTW, window and search). Run: ``python bench/class_experiments.py [--classes N]``.
"""

from __future__ import annotations

import argparse
import itertools
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "trajectories"
OUT = ROOT / "bench" / "results" / "class_experiments.md"

# Description settings per dataset. Auslan: chosen by leave-one-out DTW 1-NN within one signer
# (john, 20 signs) among windows 11/21/25/31 and degrees 4/6 (see the results file).
DESCRIBE = {
    "auslan": {"estimator": "polyfit", "window": 31, "degree": 4, "max_gap": 3},
    "msr": {"estimator": "polyfit", "window": 11, "degree": 4, "max_gap": 3},
}
DTW_WINDOW = 0.1
DTW_BOUND = 1.0


def load(kind: str, n_classes: int | None, seed: int = 0):
    """Import a dataset into a temporary folder; returns (entries, trajectories)."""
    from signature.trajectory_io import load_trajectory
    from trajsig.importers import import_dataset

    src = DATA / ("auslan_powerglove" if kind == "auslan" else "msr_action3d_real3d")
    tmp = Path(tempfile.mkdtemp(prefix=f"trajsig_{kind}_"))
    rep = import_dataset(kind, src, tmp)
    entries = list(rep.entries)
    labels = sorted({e.label for e in entries})
    if n_classes is not None and n_classes < len(labels):
        rng = np.random.default_rng(seed)
        labels = sorted(rng.choice(labels, n_classes, replace=False).tolist())
        entries = [e for e in entries if e.label in labels]
    trajs = [load_trajectory(e.resolve()) for e in entries]
    return entries, trajs, rep


def describe_all(trajs, opts):
    from signature.classify import describe_for_class

    sigs, fails = [], 0
    for tr in trajs:
        try:
            sigs.append(describe_for_class(tr, opts))
        except ValueError:
            sigs.append(None)
            fails += 1
    return sigs, fails


def centred(tr) -> np.ndarray:
    x = tr.xyz[tr.valid]
    return x - x.mean(axis=0)


def evaluate_split(entries, trajs, sigs, train_idx, test_idx, *, align: bool = False):
    """Accuracies (and timings) of the three methods on one split."""
    from signature.class_model import fit_class_models
    from signature.classify import DTWClassifier, classify_likelihood, dtw_options
    from signature.dtw_cost import ChannelScaling
    from signature.dtw_search import build_templates, knn

    tr = [i for i in train_idx if sigs[i] is not None]
    res: dict[str, float] = {}
    s_tr = [sigs[i] for i in tr]
    l_tr = [entries[i].label for i in tr]
    t0 = time.perf_counter()
    opts = dtw_options(s_tr, window=DTW_WINDOW, base=ChannelScaling(length="arc", bound=DTW_BOUND))
    models = fit_class_models(s_tr, l_tr, names=[entries[i].path for i in tr], dtw_options=opts,
                              components=(1, 6), align=align)
    res["fit_s"] = time.perf_counter() - t0
    clf = DTWClassifier.from_models(models)
    raw_ts = build_templates([centred(trajs[i]) for i in train_idx], [entries[i].label for i in train_idx])
    ok = {"sig_dtw": 0, "likelihood": 0, "raw_dtw": 0}
    t_dtw = t_lik = t_raw = 0.0
    for i in test_idx:
        lab = entries[i].label
        if sigs[i] is not None:       # undescribable queries count as errors for the signature methods
            t = time.perf_counter()
            ok["sig_dtw"] += clf.classify(sigs[i]).label == lab
            t_dtw += time.perf_counter() - t
            t = time.perf_counter()
            ok["likelihood"] += classify_likelihood(sigs[i], models).label == lab
            t_lik += time.perf_counter() - t
        q = centred(trajs[i])
        t = time.perf_counter()
        r = knn(q, raw_ts, 1, window=max(1, round(DTW_WINDOW * q.shape[0])))
        t_raw += time.perf_counter() - t
        ok["raw_dtw"] += r.labels[0] == lab
    n = len(test_idx)
    res.update({k: v / n for k, v in ok.items()})
    res.update({"n_train": len(tr), "n_test": n, "n_templates": len(clf.templates),
                "ms_per_query_sig_dtw": 1e3 * t_dtw / n, "ms_per_query_likelihood": 1e3 * t_lik / n,
                "ms_per_query_raw_dtw": 1e3 * t_raw / n})
    return res, models


def class_reproduction(models, entries, sigs, train_idx, opts, max_classes: int = 20):
    """Per class: mean ū of the GMR reproduction (re-described) to each training instance, and the
    instances' mean pairwise ū."""
    from reproduce.gmr import reproduce_class
    from signature.classify import describe_for_class
    from signature.compare import compare_signatures
    from signature.dtw_cost import ChannelScaling

    sc = ChannelScaling.from_dict(models.dtw_options["scaling"])   # the recognition features

    def ubar(a, b) -> float:
        return compare_signatures(a, b, scaling=sc, return_path=False).ubar

    rows = []
    for label in list(models.labels)[:max_classes]:
        inst = [sigs[i] for i in train_idx if sigs[i] is not None and entries[i].label == label]
        rep = reproduce_class(models.model(label))
        try:
            rep_sig = describe_for_class(rep.trajectory, opts)
        except ValueError:
            rep_sig = None
        u_rep = [ubar(rep_sig, s) for s in inst] if rep_sig else []
        u_gmr = [ubar(rep.signature, s) for s in inst]
        u_pair = [ubar(a, b) for a, b in itertools.combinations(inst, 2)]
        rows.append((label, len(inst), models.model(label).n_components,
                     float(np.mean(u_rep)) if u_rep else float("nan"), float(np.mean(u_gmr)),
                     float(np.mean(u_pair)), float(np.median(u_pair))))
    return rows


def fmt(x: float, pct: bool = False) -> str:
    return f"{100 * x:.1f} %" if pct else f"{x:.3g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--classes", type=int, default=None,
                    help="subsample Auslan to N classes (default all 95)")
    ap.add_argument("--align", choices=("none", "msr", "all"), default="msr",
                    help="datasets on which DTW-aligned class models are also evaluated (default msr)")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    if not DATA.is_dir():
        print(f"no data at {DATA}", file=sys.stderr)
        return 1
    t_all = time.perf_counter()
    lines: list[str] = []
    summary: dict[str, dict[str, float]] = {}
    repro: dict[str, list] = {}
    meta: dict[str, str] = {}
    for kind in ("msr", "auslan"):
        t0 = time.perf_counter()
        entries, trajs, rep = load(kind, args.classes if kind == "auslan" else None)
        sigs, fails = describe_all(trajs, DESCRIBE[kind])
        meta[kind] = (f"{len(entries)} recordings ({len(rep.skipped)} skipped by the importer), "
                      f"{len({e.label for e in entries})} classes, {fails} not describable; import + "
                      f"describe {time.perf_counter() - t0:.0f} s")
        print(kind, meta[kind], flush=True)
        if kind == "msr":
            splits = {"train s01–s03 / test s04–s06": (
                [i for i, e in enumerate(entries) if e.subject in ("s01", "s02", "s03")],
                [i for i, e in enumerate(entries) if e.subject in ("s04", "s05", "s06")])}
        else:
            subs = sorted({e.subject for e in entries})
            splits = {f"test {s}": ([i for i, e in enumerate(entries) if e.subject != s],
                                    [i for i, e in enumerate(entries) if e.subject == s]) for s in subs}
            # not signer-independent: a sanity check that the signatures carry class information
            splits["within john: sessions 2–4 / 1, 5 (not signer-independent)"] = (
                [i for i, e in enumerate(entries) if e.extra.get("session") in ("john2", "john3", "john4")],
                [i for i, e in enumerate(entries) if e.extra.get("session") in ("john1", "john5")])
        for name, (tr, te) in splits.items():
            for align in ((False, True) if args.align in ("all", kind) else (False,)):
                res, models = evaluate_split(entries, trajs, sigs, tr, te, align=align)
                key = f"{kind} | {name}" + (" (aligned GMM)" if align else "")
                summary[key] = res
                print(key, {k: round(v, 3) for k, v in res.items()}, flush=True)
                if not align and (kind == "msr" or name == next(iter(splits))):
                    repro[f"{kind} ({name})"] = class_reproduction(models, entries, sigs, tr, DESCRIBE[kind])
    total = time.perf_counter() - t_all

    lines += ["# Motion classes on real data: recognition and class reproduction", "",
              "Generated by `bench/class_experiments.py`"
              + (f" with `--classes {args.classes}`" if args.classes else "")
              + f" (aligned GMMs on: {args.align})"
              + f" on {platform.machine()} ({platform.python_version()}); total run time {total:.0f} s "
              "on a shared 2-core machine.", "",
              "## Data (cite as in `../shared/data/README.md`)", "",
              "- **Auslan PowerGlove**: UCI KDD archive, *Australian Sign Language signs*, M. W. Kadous "
              "(1995/1999), Nintendo PowerGlove; right-hand x, y, z, median filter k = 5, t at an assumed "
              f"25 Hz. {meta.get('auslan', '')}.",
              "- **MSR Action3D** (Real3D skeletons): W. Li, Z. Zhang, Z. Liu, *Action recognition based on "
              "a bag of 3D points*, CVPR Workshops 2010; right hand = joint 12, 15 fps, (0,0,0) frames "
              f"lost. {meta.get('msr', '')}.", "",
              "## Settings", "",
              f"- Description (`signature.describe`, polyfit): Auslan {DESCRIBE['auslan']}, MSR "
              f"{DESCRIBE['msr']}; a window longer than a recording is shortened to fit; the longest "
              "gap-free segment is used. The Auslan window/degree were chosen by leave-one-out "
              "signature DTW 1-NN within one signer (john, 20 signs; window 21 → 48.9 %, 25 → 58.1 %, "
              "31 → 61.9 %, 31 with degree 4 → 68.1 %; without the arctan bound 14.2 %), i.e. on "
              "data that is the test signer of one rotation — a mild selection bias for that rotation.",
              f"- Signature DTW 1-NN: arc-length-normalised features, signed-sqrt derivatives, robust "
              f"per-channel scales fitted on the training set, arctan bound x0 = {DTW_BOUND}, "
              f"symmetric2, Sakoe–Chiba window {DTW_WINDOW:.0%} of the query length, exact LB-pruned "
              "search (`signature.dtw_search`).",
              "- Class-model likelihood: per class a full-covariance GMM over [time, κ, κ_s, τ, τ_s, "
              "ds/dτ] rows (time- and length-normalised, asinh-scaled, 1–6 components by BIC, capped "
              "at the number of instances), mean log-density per row.",
              "- Raw-position baseline: DTW 1-NN on centred x, y, z (same DTW, window, search).",
              "- Queries that cannot be described count as errors for the two signature methods.", "",
              "## Recognition accuracy", "",
              "| dataset | split | train | test | signature DTW 1-NN | class-model likelihood | raw-position "
              "DTW 1-NN | fit s | ms/query sig DTW (templates) | ms/query raw DTW |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in summary.items():
        ds, split = key.split(" | ", 1)
        lines.append(f"| {ds} | {split} | {r['n_train']} | {r['n_test']} | {fmt(r['sig_dtw'], True)} | "
                     f"{fmt(r['likelihood'], True)} | {fmt(r['raw_dtw'], True)} | {r['fit_s']:.0f} | "
                     f"{r['ms_per_query_sig_dtw']:.1f} ({r['n_templates']}) | "
                     f"{r['ms_per_query_raw_dtw']:.1f} |")
    for ds in ("auslan", "msr"):
        rs = [r for k, r in summary.items() if k.startswith(ds) and "aligned" not in k and "within" not in k]
        if rs:
            m = {k: float(np.mean([r[k] for r in rs])) for k in ("sig_dtw", "likelihood", "raw_dtw")}
            lines.append(f"| **{ds} mean (signer/subject-independent)** | | | | "
                         f"**{fmt(m['sig_dtw'], True)}** | "
                         f"**{fmt(m['likelihood'], True)}** | **{fmt(m['raw_dtw'], True)}** | | | |")
    lines += ["", "## Does the signature beat raw data here?", ""]
    for ds in ("auslan", "msr"):
        rs = [r for k, r in summary.items() if k.startswith(ds) and "aligned" not in k and "within" not in k]
        if not rs:
            continue
        sig_best = max(np.mean([r["sig_dtw"] for r in rs]), np.mean([r["likelihood"] for r in rs]))
        raw = np.mean([r["raw_dtw"] for r in rs])
        verdict = "yes" if sig_best > raw else "no"
        lines.append(f"- **{ds}: {verdict}.** Best signature method {fmt(sig_best, True)} vs raw "
                     f"positions {fmt(raw, True)} (mean over the signer/subject-independent splits).")
    lines += ["", "The paper's claim does not hold on these recordings. Both are short (median 55 and 40 "
              "samples) and noisy (Auslan quantised to 1/128 with a non-metric z; MSR skeleton jitter "
              "and dropouts), and κ, κ_s, τ, τ_s are 2nd- to 4th-order derivatives of position, so the "
              "signature is dominated by estimation noise and by spikes at stops, where raw positions "
              "(0th order) are not. The invariances the signature buys (pose, size) matter little "
              "here: the sensors and signers share one frame. The within-signer Auslan row shows that "
              "the signatures do carry class information when the signer is the same, but they stay "
              "well below raw positions there too. DTW-aligning the class models (MSR row 'aligned "
              "GMM') hurts likelihood recognition, plausibly because aligning a query to each class's "
              "reference lets every class fit it well."]
    lines += ["", "## Class reproduction (GMR → Section-3.1 integrator, Darboux)", "",
              "Per class: mean ū (`compare_signatures` with the recognition features above: arc-length-"
              "normalised, training-set scales, arctan bound; symmetric2, no window) from the "
              "re-described GMR reproduction to each training instance, from the GMR signature itself, "
              "and the mean / median ū between the training instances.", ""]
    for name, rows in repro.items():
        lines += [f"### {name}", "", "| class | instances | K | ū(reproduction, instances) | "
                  "ū(GMR signature, instances) | ū(instances) mean | ū(instances) median |",
                  "|---|---|---|---|---|---|---|"]
        for lab, n, k, ur, ug, up, upm in rows:
            lines.append(f"| {lab} | {n} | {k} | {fmt(ur)} | {fmt(ug)} | {fmt(up)} | {fmt(upm)} |")
        arr = np.array([[r[3], r[4], r[5]] for r in rows], dtype=float)
        better = int(np.sum(arr[:, 0] < arr[:, 2]))
        m_rep, m_pair = float(np.nanmean(arr[:, 0])), float(np.nanmean(arr[:, 2]))
        lines += ["", f"Reproduction closer to the instances than they are to each other in {better} of "
                  f"{len(rows)} classes (mean ū {m_rep:.3g} vs {m_pair:.3g}): on average the GMR "
                  f"reproduction is {'closer to' if m_rep < m_pair else 'further from'} the training "
                  f"instances than they are to each other ({100 * (m_rep / m_pair - 1):+.0f} %).", ""]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out} in {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
