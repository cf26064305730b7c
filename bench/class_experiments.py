"""Motion-class experiments on real data (issue 7): recognition accuracy on signer/subject-
independent splits and class reproduction quality. Writes ``bench/results/class_experiments.md``.

Datasets (``../shared/data/trajectories``, see ``../shared/data/README.md``):
- Auslan PowerGlove (UCI, Kadous): train on two of the three signers, test on the third, all
  three rotations.
- MSR Action3D Real3D (Li, Zhang, Liu 2010): train on subjects 1–3, test on 4–6.

Methods: signature DTW 1-NN (``signature.classes.classify.DTWClassifier``), class-model likelihood
(``signature.classes.classify.classify_likelihood``), and two raw-position DTW 1-NN baselines (centred
x, y, z with a 10 % window; and the raw variant chosen by cross-validation). The description and
DTW settings per dataset (``DESCRIBE``, ``SIG_DTW``, ``RAW``) were chosen on the training
subjects only by ``bench/signature_tuning.py``. Run: ``python bench/class_experiments.py [--classes N]``.
"""

from __future__ import annotations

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

# Settings per dataset, chosen by cross-validation on the training subjects only
# (bench/signature_tuning.py → bench/results/signature_tuning.md). SIG_DTW: signature DTW 1-NN channel
# weights [κ, κ_s, τ, τ_s], arctan bound, arc-length resampling, Sakoe–Chiba window (fraction).
# RAW: the raw-position baseline's CV-chosen variant (size-normalised, arc resampling, window).
DESCRIBE = {
    "auslan": {"estimator": "polyfit", "window": 21, "degree": 4, "max_gap": 3,
               "smooth": [["wavelet", {}]]},
    "msr": {"estimator": "polyfit", "window": 15, "degree": 4, "max_gap": 3,
            "smooth": [["wavelet", {}]]},
}
SIG_DTW = {
    "auslan": {"weights": (1.0, 1.0, 1.0, 1.0), "bound": 2.0, "arc_resample": True, "window": 0.2},
    "msr": {"weights": (1.0, 0.0, 0.0, 0.0), "bound": 2.0, "arc_resample": True, "window": 0.1},
}
RAW = {
    "auslan": {"size": False, "arc": False, "window": 0.1},
    "msr": {"size": False, "arc": True, "window": 0.2},
}
DTW_WINDOW = 0.1          # the plain centred raw baseline (as before tuning)
# The previous run of this script (all four channels, bound 1, no resampling, window 10 %; polyfit
# window 31 (Auslan) / 11 (MSR), no smoothing), kept as the "before" record.
DISCUSSION = (
    'What the tuning found (`bench/results/signature_tuning.md`): the largest single gain is '
    'resampling the signatures to uniform arc length before DTW (CV on the training subjects: MSR'
    ' 14 % → 25–34 %, Auslan 6 % → 12–13 %), with a narrow band; without it the band forces the '
    'curvature profiles of instances performed at different speeds out of register. On MSR, κ '
    'alone beats any use of τ, κ_s, τ_s: torsion of a 15-fps skeleton joint and the 3rd/4th-'
    'derivative channels are estimation noise. On Auslan all four channels (with a wider arctan '
    "bound) were marginally best, but κ-only settings are within a fold's noise. Wavelet "
    'smoothing before describing helps a little on MSR (CV 30 % → 34 %) and not measurably on '
    'Auslan. The gains are real but bounded: the signature of these short (median 40–55 samples),'
    ' noisy recordings is a 2nd- to 4th-order derivative of position, dominated by estimation '
    'noise and by spikes at stops, while raw positions (0th order) are not; and the invariances '
    'the signature buys (pose, size) matter little here, since sensors and signers share one '
    'frame — size normalisation even *hurts* the raw baseline. CV accuracies are optimistic (best'
    ' of 96 settings on few folds); the test accuracies above are the honest ones. The within-'
    'signer Auslan row shows the signatures do carry class information when the signer is the '
    "same. Caveats: (1) 'before' was measured with the estimator code of the previous commit, "
    'which colleagues have since changed: the old settings with the current code give 16.3 % '
    'signature DTW on MSR (`tests/signature/classes/test_classify.py`) and 23.5 % likelihood '
    '(measured once for '
    'this note, not used for selection), so the MSR likelihood drop (28.8 % → 22.9 %) comes from '
    'that change, not from the tuning; (2) the description was tuned for signature DTW across '
    'subjects, not for the GMMs nor within a signer: the within-signer Auslan row dropped '
    '(signature DTW 29.5 % → 25.3 %, likelihood 33.3 % → 26.0 %); (3) 17 Auslan recordings were '
    'not describable in this run because the wavelet smoother returns NaN for a coordinate whose '
    'finest details are all zero — `describe_for_class` now keeps such values unsmoothed (fixed '
    'after this run); here they counted as errors (≤ 0.6 % of queries).'
)
BEFORE = {
    "msr": {"sig_dtw": 0.144, "likelihood": 0.288, "raw_dtw": 0.575},
    "auslan": {"sig_dtw": 0.029, "likelihood": 0.032, "raw_dtw": 0.093},
}


def load(kind: str, n_classes: int | None, seed: int = 0):
    """Import a dataset into a temporary folder; returns (entries, trajectories)."""
    from trajsig.signature.trajectory_io import load_trajectory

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
    from trajsig.signature.classes.classify import describe_for_class
    from trajsig.signature.estimation.options import DescribeOptions

    sigs, fails = [], 0
    for tr in trajs:
        try:
            sigs.append(describe_for_class(tr, DescribeOptions.from_json(opts)))
        except ValueError:
            sigs.append(None)
            fails += 1
    return sigs, fails


def centred(tr) -> np.ndarray:
    x = tr.xyz[tr.valid]
    return x - x.mean(axis=0)


def raw_features(tr, *, size: bool = False, arc: bool = False) -> np.ndarray:
    """Raw-position baseline features (n, 3): the valid positions centred on their mean; with
    ``size`` divided by their RMS radius (size-normalised); with ``arc`` resampled (same count)
    uniformly in cumulative chord length (linear interpolation)."""
    x = centred(tr)
    if arc and x.shape[0] >= 2:
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
        keep = np.concatenate([[True], np.diff(s) > 1e-12 * max(s[-1], 1e-300)])
        if keep.sum() >= 2:
            s, xk = s[keep], x[keep]
            grid = np.linspace(0.0, s[-1], x.shape[0])
            x = np.column_stack([np.interp(grid, s, xk[:, c]) for c in range(3)])
            x -= x.mean(axis=0)
    if size:
        r = float(np.sqrt(np.mean(np.sum(x * x, axis=1))))
        if r > 0:
            x = x / r
    return x


def evaluate_split(kind, entries, trajs, sigs, train_idx, test_idx, *, align: bool = False):
    """Accuracies (and timings) of the methods on one split."""
    from trajsig.signature.classes import fit_class_models
    from trajsig.signature.classes.classify import DTWClassifier, classify_likelihood, dtw_options
    from trajsig.signature.matching.dtw_cost import FeatureScaling
    from trajsig.signature.matching.dtw_search import build_templates, knn

    tr = [i for i in train_idx if sigs[i] is not None]
    res: dict[str, float] = {}
    s_tr = [sigs[i] for i in tr]
    l_tr = [entries[i].label for i in tr]
    t0 = time.perf_counter()
    cfg = SIG_DTW[kind]
    opts = dtw_options(s_tr, window=cfg["window"], arc_resample=cfg["arc_resample"],
                       base=FeatureScaling(length="arc", bound=cfg["bound"], weights=cfg["weights"]))
    models = fit_class_models(s_tr, l_tr, names=[entries[i].path for i in tr], dtw_options=opts,
                              components=(1, 6), align=align)
    res["fit_s"] = time.perf_counter() - t0
    clf = DTWClassifier.from_models(models)
    raw_ts = build_templates([centred(trajs[i]) for i in train_idx], [entries[i].label for i in train_idx])
    rcfg = RAW[kind]
    raw2_ts = build_templates([raw_features(trajs[i], size=rcfg["size"], arc=rcfg["arc"]) for i in train_idx],
                              [entries[i].label for i in train_idx])
    ok = {"sig_dtw": 0, "likelihood": 0, "raw_dtw": 0, "raw_cv": 0}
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
        q2 = raw_features(trajs[i], size=rcfg["size"], arc=rcfg["arc"])
        r2 = knn(q2, raw2_ts, 1, window=max(1, round(rcfg["window"] * q2.shape[0])))
        ok["raw_cv"] += r2.labels[0] == lab
    n = len(test_idx)
    res.update({k: v / n for k, v in ok.items()})
    res.update({"n_train": len(tr), "n_test": n, "n_templates": len(clf.templates),
                "ms_per_query_sig_dtw": 1e3 * t_dtw / n, "ms_per_query_likelihood": 1e3 * t_lik / n,
                "ms_per_query_raw_dtw": 1e3 * t_raw / n})
    return res, models


def class_reproduction(models, entries, sigs, train_idx, opts, max_classes: int = 20):
    """Per class: mean ū of the GMR reproduction (re-described) to each training instance, and the
    instances' mean pairwise ū."""
    from trajsig.reproduce.gmr import reproduce_class
    from trajsig.signature.classes.classify import describe_for_class
    from trajsig.signature.estimation.options import DescribeOptions
    from trajsig.signature.matching.compare import compare_signatures
    from trajsig.signature.matching.dtw_cost import FeatureScaling

    sc = FeatureScaling.from_dict(models.dtw_options["scaling"])   # the recognition features

    def ubar(a, b) -> float:
        return compare_signatures(a, b, scaling=sc, return_path=False).ubar

    rows = []
    for label in list(models.labels)[:max_classes]:
        inst = [sigs[i] for i in train_idx if sigs[i] is not None and entries[i].label == label]
        rep = reproduce_class(models.model(label))
        try:
            rep_sig = describe_for_class(rep.trajectory, DescribeOptions.from_json(opts))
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
    from recog_common import bench_parser, data_missing

    ap = bench_parser(__doc__, OUT)
    ap.add_argument("--classes", type=int, default=None,
                    help="subsample Auslan to N classes (default all 95)")
    ap.add_argument("--align", choices=("none", "msr", "all"), default="msr",
                    help="datasets on which DTW-aligned class models are also evaluated (default msr)")
    args = ap.parse_args(argv)
    if data_missing(DATA):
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
                res, models = evaluate_split(kind, entries, trajs, sigs, tr, te, align=align)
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
              "## Settings (chosen by cross-validation on the training subjects only)", "",
              "All settings below were chosen by `bench/signature_tuning.py` (results in "
              "`bench/results/signature_tuning.md`): MSR by leave-one-subject-out over s01–s03 (the test "
              "subjects s04–s06 never enter); Auslan on 20 classes by andrew → john and john → andrew, "
              "the training signers of the 'test adam' rotation — clean for that rotation, but the "
              "test signers of the other two rotations took part in the selection (a mild bias there).",
              "",
              "- Description (`signature.classes.classify.describe_for_class`, polyfit): Auslan "
              f"{DESCRIBE['auslan']}, "
              f"MSR {DESCRIBE['msr']}; `smooth` = smoothers applied before describing "
              "(`signature.smoothing`); a window longer than a recording is shortened to fit; the longest "
              "gap-free segment is used.",
              f"- Signature DTW 1-NN: Auslan {SIG_DTW['auslan']}, MSR {SIG_DTW['msr']} — channel weights "
              "over [κ, κ_s, τ, τ_s], arc-length-normalised features, signed-sqrt derivatives, robust "
              "per-channel scales fitted on the training set, arctan bound x0, signatures resampled to "
              "uniform arc length (`arc_resample`), symmetric2, Sakoe–Chiba window as a fraction of the "
              "query length, exact LB-pruned search (`signature.matching.dtw_search`).",
              "- Class-model likelihood: per class a full-covariance GMM over [time, κ, κ_s, τ, τ_s, "
              "ds/dτ] rows (time- and length-normalised, asinh-scaled, 1–6 components by BIC, capped "
              "at the number of instances), mean log-density per row; it uses the description above "
              "(its own options were not tuned).",
              f"- Raw-position baselines (same DTW and search): *centred* — centred x, y, z, window "
              f"{DTW_WINDOW:.0%} (the baseline before tuning); *CV-chosen* — Auslan {RAW['auslan']}, "
              f"MSR {RAW['msr']} (`size`: divided by the RMS radius; `arc`: resampled uniformly in chord "
              "length). The baseline got the same tuning budget as the signature, so the comparison "
              "stays fair.",
              "- Queries that cannot be described count as errors for the two signature methods.", "",
              "## Recognition accuracy", "",
              "| dataset | split | train | test | signature DTW 1-NN | class-model likelihood | raw centred "
              "DTW 1-NN | raw CV-chosen DTW 1-NN | fit s | ms/query sig DTW (templates) | ms/query raw DTW |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in summary.items():
        ds, split = key.split(" | ", 1)
        lines.append(f"| {ds} | {split} | {r['n_train']} | {r['n_test']} | {fmt(r['sig_dtw'], True)} | "
                     f"{fmt(r['likelihood'], True)} | {fmt(r['raw_dtw'], True)} | {fmt(r['raw_cv'], True)} | "
                     f"{r['fit_s']:.0f} | {r['ms_per_query_sig_dtw']:.1f} ({r['n_templates']}) | "
                     f"{r['ms_per_query_raw_dtw']:.1f} |")
    means: dict[str, dict[str, float]] = {}
    for ds in ("auslan", "msr"):
        rs = [r for k, r in summary.items() if k.startswith(ds) and "aligned" not in k and "within" not in k]
        if rs:
            m = {k: float(np.mean([r[k] for r in rs]))
                 for k in ("sig_dtw", "likelihood", "raw_dtw", "raw_cv")}
            means[ds] = m
            lines.append(f"| **{ds} mean (signer/subject-independent)** | | | | "
                         f"**{fmt(m['sig_dtw'], True)}** | **{fmt(m['likelihood'], True)}** | "
                         f"**{fmt(m['raw_dtw'], True)}** | **{fmt(m['raw_cv'], True)}** | | | |")
    lines += ["", "## Before and after tuning (mean over the signer/subject-independent splits)", "",
              "'Before' is the previous run of this script (all four channels, bound 1, no resampling, "
              "10 % window; polyfit window 31 (Auslan) / 11 (MSR), no smoothing).", "",
              "| dataset | signature DTW 1-NN before → after | class-model likelihood before → after | "
              "raw centred | raw CV-chosen |", "|---|---|---|---|---|"]
    for ds, m in means.items():
        b = BEFORE[ds]
        lines.append(f"| {ds} | {fmt(b['sig_dtw'], True)} → {fmt(m['sig_dtw'], True)} | "
                     f"{fmt(b['likelihood'], True)} → {fmt(m['likelihood'], True)} | "
                     f"{fmt(m['raw_dtw'], True)} | {fmt(m['raw_cv'], True)} |")
    lines += ["", "## Does the signature beat raw data here?", ""]
    for ds, m in means.items():
        sig_best = max(m["sig_dtw"], m["likelihood"])
        raw = max(m["raw_dtw"], m["raw_cv"])
        verdict = "yes" if sig_best > raw else "no"
        lines.append(f"- **{ds}: {verdict}.** Best signature method {fmt(sig_best, True)} vs best "
                     f"raw-position baseline {fmt(raw, True)} (mean over the signer/subject-independent "
                     "splits).")
    lines += ["", DISCUSSION]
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
