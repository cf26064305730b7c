"""Recognition on people the training never saw, as recorded and with the camera moved (issue 14).
Writes ``bench/results/recognition.md`` and confusion-matrix PNGs ``bench/results/recognition_*.png``.

Splits (``bench/recog_common.py``): MSR Action3D right hand, s01–s03 → s04–s06; Auslan PowerGlove,
95 signs, andrew + john → adam (every ``--auslan-every``-th test recording, for time). Each test
set is classified as recorded, with every recording turned about the vertical (+y) by a random
angle, and by a random 3-D rotation (seed 0). Methods: DTW 1-NN with every feature set and
invariance of ``MotionClassifier`` at its cross-validated settings (``TUNED_SPECS``), the raw-
position baseline (centred positions, no resampling, 10 % band: the issue's "raw-position DTW"),
and the paper's signature (MSR only: describing ~600 recordings per test set is minutes).
Nothing here is tuned. Run: ``python bench/recognition.py [--auslan-every 8]``.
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
    d.text((10, 10), title + "  (row-normalised; dark = 0, yellow = 1)", fill="black")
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


def main(argv=None) -> int:
    from trajsig.signature.classes.motion_classifier import DEFAULT_SPEC, TUNED_SPECS

    from trajsig.importers import MSR_ACTIONS

    ap = bench_parser(__doc__, OUT)
    ap.add_argument("--auslan-every", type=int, default=8)
    args = ap.parse_args(argv)
    if data_missing():
        return 1
    t_all = time.perf_counter()
    out = Path(args.out)
    lines = ["# Recognition on unseen people, as recorded and with the camera moved", "",
             f"`python bench/recognition.py --auslan-every {args.auslan_every}` — "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, Python "
             f"{platform.python_version()}, shared 2-core machine (times per query are wall time under "
             "load). DTW 1-NN, symmetric2, 10 % band, ranked by ū (Eq. 15). Test sets: as recorded; every "
             "recording turned about the vertical by a random angle (yaw); by a random 3-D rotation. "
             "Settings per invariance from `bench/recog_tuning.py` (training subjects only); "
             f"default of `trajsig learn`: features `{DEFAULT_SPEC.features}`, invariance "
             f"`{DEFAULT_SPEC.invariance}`.", ""]
    for kind in ("msr", "auslan"):
        entries, recs = load(kind)
        labels = [e.label for e in entries]
        train, test = test_split(kind, entries)
        if kind == "auslan":
            test = test[::args.auslan_every]
        title = ("MSR Action3D right hand, s01–s03 → s04–s06" if kind == "msr" else
                 f"Auslan PowerGlove, 95 signs, andrew + john → adam (every {args.auslan_every}th)")
        lines += [f"## {title}", "", f"{len(train)} templates, {len(test)} test recordings.", "",
                  "| method | features | invariance | as recorded | yaw-rotated | 3-D rotated | ms/query |",
                  "|---|---|---|---:|---:|---:|---:|"]
        res = {"raw": raw_eval(recs, labels, train, test)}
        rows = [("raw-position DTW (baseline)", "centred xyz", "none", res["raw"])]
        default_pred = None
        for inv, base in TUNED_SPECS.items():
            for feat in ("position", "position+invariant", "invariant"):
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
            lines.append(f"| {name} | {feat} | {inv} | " + " | ".join(f"{100 * r[m][0]:.1f} %" for m in MODES)
                         + f" | {np.mean([r[m][1] for m in MODES]):.1f} |")
        names = sorted(set(labels))
        names_shown = names
        if kind == "msr":
            names_shown = [f"{c} {MSR_ACTIONS.get(int(c[1:]), '')}" for c in names]
        if default_pred is not None:
            png = out.parent / f"recognition_{kind}_default.png"
            shown = dict(zip(names, names_shown, strict=True))
            confusion_png([shown[x] for x in labels], test, [shown[x] for x in default_pred["recorded"][2]],
                          names_shown, png,
                          f"{title}: default, as recorded")
            lines += ["", f"Confusion matrix of the default (as recorded): `{png.name}`.", "",
                      "Per-class accuracy of the default (as recorded / yaw-rotated):", ""]
            per = []
            for c in names:
                ii = [k for k, i in enumerate(test) if labels[i] == c]
                if not ii:
                    continue
                a = np.mean([default_pred["recorded"][2][k] == c for k in ii])
                b = np.mean([default_pred["yaw"][2][k] == c for k in ii])
                nm = MSR_ACTIONS.get(int(c[1:]), c) if kind == "msr" else c
                per.append(f"{nm} {100 * a:.0f}/{100 * b:.0f}")
            lines += ["; ".join(per), ""]
        lines.append("")
    lines.append(f"Total run time {time.perf_counter() - t_all:.0f} s.")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
