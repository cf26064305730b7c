"""Recognition on people the training never saw, as recorded and with the camera moved (issue 14).
Writes ``bench/results/recognition.md`` and confusion-matrix PNGs ``bench/results/recognition_*.png``.

Splits (``bench/recog_common.py``): MSR Action3D right hand, s01–s03 → s04–s06; Auslan PowerGlove,
95 signs, andrew + john → adam (all of adam's recordings; ``--auslan-every`` k for a quick look). Each test
set is classified as recorded, with every recording turned about the vertical (+y) by a random
angle, and by a random 3-D rotation (seed 0). Methods: DTW 1-NN with every feature set and
invariance of ``MotionClassifier`` at its cross-validated settings (``TUNED_SPECS``), the raw-
position baseline (centred positions, no resampling, 10 % band: the issue's "raw-position DTW"),
and the paper's signature (MSR only: describing ~3200 Auslan recordings is many minutes). On Auslan
``--auslan-methods core`` (the default) runs the raw baseline, the default and the tuned
``rotation`` setting; ``all`` every combination. Nothing here is tuned.
Run: ``python bench/recognition.py [--datasets msr auslan] [--auslan-methods all]``.
"""

from __future__ import annotations

import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from recog_common import ROOT, bench_parser, data_missing, evaluate, load, per_mode, rotate, test_split

OUT = ROOT / "bench" / "results" / "recognition.md"
MODES = ("recorded", "yaw", "rotation")


def raw_eval(recs, labels, train, test, seed=0):
    """The raw-position baseline: centred valid positions, DTW 1-NN, 10 % band."""
    from trajsig.signature.matching.dtw_search import build_templates, knn

    def centred(r):
        x = r.xyz[np.all(np.isfinite(r.xyz), axis=1)]
        return x - x.mean(axis=0)

    ts = build_templates([centred(recs[i]) for i in train], [labels[i] for i in train])

    def correct(i, mode, rng):
        q = centred(rotate(recs[i], mode, rng))
        return knn(q, ts, 1, window=max(1, round(0.1 * len(q)))).labels[0] == labels[i]

    return per_mode(correct, test, MODES, seed)


def signature_eval(recs, labels, train, test, seed=0):
    """The paper's signature (default describe options, CV-free), DTW 1-NN (``DTWClassifier``)."""
    from trajsig.signature.classes.classify import DTWClassifier, describe_for_class
    from trajsig.signature.trajectory import Trajectory

    def sig(r):
        try:
            return describe_for_class(Trajectory(r.t, r.xyz))
        except ValueError:
            return None

    tr = [(sig(recs[i]), labels[i]) for i in train]
    tr = [(s, lab) for s, lab in tr if s is not None]
    clf = DTWClassifier.from_signatures([s for s, _ in tr], [lab for _, lab in tr], arc_resample=True)

    def correct(i, mode, rng):
        s = sig(rotate(recs[i], mode, rng))
        return s is not None and clf.classify(s).label == labels[i]

    return per_mode(correct, test, MODES, seed)


def confusion_png(labels, test, pred, names, path: Path, title: str) -> None:
    """Row-normalised confusion matrix as a PNG (Pillow): true class down, predicted across."""
    from PIL import Image, ImageDraw

    idx = {c: k for k, c in enumerate(names)}
    m = np.zeros((len(names), len(names)))
    for i, p in zip(test, pred, strict=True):
        m[idx[labels[i]], idx[p]] += 1
    m /= np.maximum(m.sum(axis=1, keepdims=True), 1)
    cell = 24 if len(names) <= 25 else 9
    left, top = 170, 40
    size = cell * len(names)
    img = Image.new("RGB", (left + size + 20, top + size + 170), "white")
    d = ImageDraw.Draw(img)
    ascii_title = title.replace("–", "-").replace("→", "->")   # the default bitmap font has no such glyphs
    d.text((10, 10), ascii_title + "  (row-normalised; dark = 0, yellow = 1)", fill="black")
    for r in range(len(names)):
        for c in range(len(names)):
            v = m[r, c]
            col = (int(255 * v), int(40 + 200 * v), int(90 * (1 - v)))
            x0, y0 = left + c * cell, top + r * cell
            d.rectangle([x0, y0, x0 + cell - 1, y0 + cell - 1], fill=col)
        if cell >= 20 or r % 5 == 0:
            d.text((5, top + r * cell + max(0, cell // 2 - 6)), names[r][:26], fill="black")
    for c in range(0, len(names), 1 if cell >= 20 else 5):
        lab = Image.new("RGB", (160, 12), "white")
        ImageDraw.Draw(lab).text((0, 0), names[c][:26], fill="black")
        img.paste(lab.rotate(90, expand=True), (left + c * cell + max(0, cell // 2 - 6), top + size + 5))
    d.text((left, top + size + 160 - 8), "predicted ->", fill="black")
    img.save(path)


TITLES = {"msr": "MSR Action3D right hand, s01–s03 → s04–s06",
          "auslan": "Auslan PowerGlove, 95 signs, andrew + john → adam"}
CORE = {"yaw": ("position",), "rotation": ("position+invariant",), "none": ()}
"""Auslan methods with ``--auslan-methods core``: the default and the tuned ``rotation`` setting
(plus the raw baseline); ``all`` runs every feature set × invariance as for MSR."""


def dataset_section(kind: str, every: int, methods: str, out: Path) -> list[str]:
    """The results section of one dataset (table, confusion PNG of the default, per-class)."""
    from trajsig.signature.classes.motion_classifier import DEFAULT_SPEC, TUNED_SPECS

    from trajsig.importers import MSR_ACTIONS

    entries, recs = load(kind)
    labels = [e.label for e in entries]
    train, test = test_split(kind, entries)
    test = test[::every]
    title = TITLES[kind] + (f" (every {every}th test recording)" if every > 1 else "")
    lines = [f"## {title}", "",
             f"{len(train)} templates, {len(test)} test recordings"
             + (" (all of the test subject(s))." if every == 1 else "."), "",
             "| method | features | invariance | as recorded | yaw-rotated | 3-D rotated "
             "| ms/query wall | ms/query CPU |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    rows = [("raw-position DTW (baseline)", "centred xyz", "none", raw_eval(recs, labels, train, test))]
    print(kind, "raw", {m: round(v[0], 3) for m, v in rows[0][3].items()}, flush=True)
    default_pred = None
    for inv, base in TUNED_SPECS.items():
        feats = (("position", "position+invariant", "invariant") if kind == "msr" or methods == "all"
                 else CORE[inv])
        for feat in feats:
            spec = dataclasses.replace(base, features=feat)
            r = evaluate(recs, labels, train, test, spec=spec, modes=MODES, predictions=True)
            tag = " **(default)**" if spec == DEFAULT_SPEC else ""
            rows.append((f"motion DTW{tag}", feat, inv, r))
            if spec == DEFAULT_SPEC:
                default_pred = r
            print(kind, feat, inv, {m: round(v[0], 3) for m, v in r.items()}, flush=True)
    if kind == "msr":
        rows.append(("paper's signature, arc-resampled", "signature", "(inherent)",
                     signature_eval(recs, labels, train, test)))
    for name, feat, inv, r in rows:
        wall, cpu = (np.mean([r[m][j] for m in MODES]) for j in (1, 2))
        lines.append(f"| {name} | {feat} | {inv} | " + " | ".join(f"{100 * r[m][0]:.1f} %" for m in MODES)
                     + f" | {wall:.1f} | {cpu:.1f} |")
    names = sorted(set(labels))
    names_shown = names
    if kind == "msr":
        names_shown = [f"{c} {MSR_ACTIONS.get(int(c[1:]), '')}" for c in names]
    if default_pred is not None:
        png = out.parent / f"recognition_{kind}_default.png"
        shown = dict(zip(names, names_shown, strict=True))
        confusion_png([shown[x] for x in labels], test, [shown[x] for x in default_pred["recorded"][3]],
                      names_shown, png, f"{title}: default, as recorded")
        lines += ["", f"Confusion matrix of the default (as recorded): `{png.name}`.", "",
                  "Per-class accuracy of the default, % (as recorded / yaw-rotated / 3-D rotated; "
                  "test recordings per class in brackets):", ""]
        per = []
        for c in names:
            ii = [k for k, i in enumerate(test) if labels[i] == c]
            if not ii:
                continue
            a, b, d = (100 * np.mean([default_pred[m][3][k] == c for k in ii]) for m in MODES)
            nm = MSR_ACTIONS.get(int(c[1:]), c) if kind == "msr" else c
            per.append(f"{nm} {a:.0f}/{b:.0f}/{d:.0f} ({len(ii)})")
        lines += ["; ".join(per), ""]
    return [*lines, ""]


def merge_sections(path: Path, header: list[str], sections: dict[str, list[str]], footer: str) -> str:
    """The results file: ``header``, then per dataset the new section, or the one already in
    ``path`` for a dataset not run this time; then ``footer``."""
    old: dict[str, list[str]] = {}
    if path.is_file():
        cur = None
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.startswith("## "):
                cur = next((k for k, t in TITLES.items() if line[3:].startswith(t.split(",")[0])), None)
                if cur:
                    old[cur] = []
            elif line.startswith("Total run time") or line.startswith("Run times"):
                cur = None
            if cur:
                old[cur].append(line)
    body: list[str] = []
    for kind in TITLES:
        sec = sections.get(kind) or old.get(kind)
        if sec:
            body += sec
    return "\n".join(header + body + [footer]) + "\n"


def main(argv=None) -> int:
    from trajsig.signature.classes.motion_classifier import DEFAULT_SPEC

    ap = bench_parser(__doc__, OUT)
    ap.add_argument("--datasets", nargs="+", choices=tuple(TITLES), default=list(TITLES))
    ap.add_argument("--auslan-every", type=int, default=1)
    ap.add_argument("--auslan-methods", choices=("core", "all"), default="core")
    args = ap.parse_args(argv)
    if data_missing():
        return 1
    out = Path(args.out)
    header = ["# Recognition on unseen people, as recorded and with the camera moved", "",
              "`python bench/recognition.py` (sections of a dataset are replaced only when that "
              "dataset is run: `--datasets msr auslan`); x86_64, Python "
              f"{platform.python_version()}, shared 2-core machine: per-query times are wall and CPU "
              "(process_time) after a warm-up query, under load. DTW 1-NN, symmetric2, 10 % band, "
              "ranked by ū (Eq. 15). Test sets: as recorded; every recording turned about the vertical "
              "by a random angle (yaw); by a random 3-D rotation (seed 0). Settings per invariance from "
              "`bench/recog_tuning.py` (training subjects only); default of `trajsig learn`: features "
              f"`{DEFAULT_SPEC.features}`, invariance `{DEFAULT_SPEC.invariance}`. Data: MSR Action3D "
              "(Li, Zhang, Liu, CVPR-W 2010) and UCI Auslan PowerGlove (Kadous 1995/1999, UCI KDD "
              "archive), from `../shared/data/trajectories`. The shared Auslan copy holds the signers "
              "adam, andrew and john only, so the unseen-signer test is andrew + john → adam (adam never "
              "enters the tuning).", ""]
    sections, times = {}, []
    for kind in args.datasets:
        t0, c0 = time.perf_counter(), time.process_time()
        sections[kind] = dataset_section(kind, args.auslan_every if kind == "auslan" else 1,
                                         args.auslan_methods, out)
        times.append(f"{kind} {time.perf_counter() - t0:.0f} s wall / {time.process_time() - c0:.0f} s CPU "
                     f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())})")
        out.write_text(merge_sections(out, header, sections, "Run times: " + "; ".join(times) + "."),
                       encoding="utf-8")
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
