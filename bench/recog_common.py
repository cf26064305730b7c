"""Shared helpers of the recognition benchmarks: the real datasets, subject-independent splits,
test-set rotations, DTW 1-NN evaluation of motion features, and the command-line start every
tuning script shares (``bench/recog_tuning.py``, ``bench/recognition.py``,
``bench/signature_tuning.py``, ``bench/class_experiments.py``)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_CANDIDATES = [ROOT.parent / "shared" / "data" / "trajectories",
               ROOT.parents[1] / "shared" / "data" / "trajectories"]
DATA = next((p for p in _CANDIDATES if p.is_dir()), _CANDIDATES[0])
UP = np.array([0.0, 1.0, 0.0])   # MSR Action3D and Auslan PowerGlove: +y is up
MSR_TRAIN = ("s01", "s02", "s03")
AUSLAN_TEST = "adam"


def bench_parser(doc: str, out: Path) -> argparse.ArgumentParser:
    """The parser every recognition benchmark starts from: its description is the first line of
    the script's docstring ``doc``; ``--out`` (default ``out``) names the results file."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default=str(out))
    return ap


def data_missing(data: Path = DATA) -> bool:
    """True (after saying so on stderr) when the shared trajectory data ``data`` is not here."""
    if data.is_dir():
        return False
    print(f"no data at {data}", file=sys.stderr)
    return True


def per_mode(predict: Callable[[int, str, np.random.Generator], bool], test: Sequence[int],
             modes: Sequence[str], seed: int = 0) -> dict[str, tuple[float, float]]:
    """Accuracy and ms per query of ``predict(i, mode, rng) -> correct?`` over the test indices,
    for each test-set rotation mode (a fresh ``rng`` seeded ``seed`` per mode)."""
    out = {}
    for mode in modes:
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        ok = [predict(i, mode, rng) for i in test]
        out[mode] = (float(np.mean(ok)), 1e3 * (time.perf_counter() - t0) / len(test))
    return out


@dataclass(frozen=True)
class Entry:
    """One recording of a dataset: class label, subject and source file."""

    label: str
    subject: str
    path: str


def load(kind: str, n_classes: int | None = None, seed: int = 0):
    """Read ``kind`` (msr/auslan) straight from the shared data with the importers' readers
    (``n_classes`` random classes, seed ``seed``): (entries, Recordings)."""
    from trajsig.signature.classes.motion_classifier import Recording

    from trajsig.importers import (
        EmptyRecordingError,
        iter_auslan,
        iter_msr,
        read_auslan_sign,
        read_msr_skeleton,
    )

    src = DATA / ("auslan_powerglove" if kind == "auslan" else "msr_action3d_real3d")
    items = list(iter_auslan(src) if kind == "auslan" else iter_msr(src))
    labels = sorted({it[1] for it in items})
    if n_classes is not None and n_classes < len(labels):
        keep = set(np.random.default_rng(seed).choice(labels, n_classes, replace=False).tolist())
        items = [it for it in items if it[1] in keep]
    entries, recs = [], []
    for f, label, subject, _ in items:
        try:
            tr = read_auslan_sign(f) if kind == "auslan" else read_msr_skeleton(f)
        except EmptyRecordingError:
            continue
        entries.append(Entry(label, subject, str(f)))
        recs.append(Recording(tr.t, tr.xyz, tuple(UP)))
    return entries, recs


def test_split(kind: str, entries) -> tuple[list[int], list[int]]:
    """The subject-independent outside split: MSR s01–s03 → s04–s06; Auslan andrew, john → adam."""
    if kind == "msr":
        tr = [i for i, e in enumerate(entries) if e.subject in MSR_TRAIN]
    else:
        tr = [i for i, e in enumerate(entries) if e.subject != AUSLAN_TEST]
    te = [i for i in range(len(entries)) if i not in set(tr)]
    return tr, te


def cv_folds(kind: str, entries) -> list[tuple[list[int], list[int]]]:
    """Leave-one-subject-out over the *training* subjects of :func:`test_split` only."""
    tr, _ = test_split(kind, entries)
    subs = sorted({entries[i].subject for i in tr})
    return [([i for i in tr if entries[i].subject != s], [i for i in tr if entries[i].subject == s])
            for s in subs]


def rotate(rec, mode: str, rng: np.random.Generator):
    """``rec`` turned about its up direction by a random angle (``yaw``), by a random 3-D rotation
    (``rotation``), or unchanged (``recorded``)."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    if mode == "recorded":
        return rec
    if mode == "yaw":
        r = Rotation.from_rotvec(rng.uniform(0.0, 2 * np.pi) * np.asarray(rec.up)).as_matrix()
    else:
        r = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    return replace(rec, xyz=rec.xyz @ r.T)


def evaluate(recs, labels, train, test, *, spec=None, window=0.1, modes=("recorded",), seed=0,
             predictions: bool = False):
    """Accuracy per test-set rotation mode of motion-feature DTW 1-NN (or the paper's signature
    when ``spec`` is the string ``"signature"``); also ms per query, and the predictions."""
    from trajsig.signature.classes.motion_classifier import MotionClassifier

    clf = MotionClassifier.fit([recs[i] for i in train], [labels[i] for i in train], spec=spec,
                               window=window)
    out = {}
    for mode in modes:
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        pred = [clf.classify(rotate(recs[i], mode, rng)).label for i in test]
        ms = 1e3 * (time.perf_counter() - t0) / len(test)
        acc = float(np.mean([p == labels[i] for p, i in zip(pred, test, strict=True)]))
        out[mode] = (acc, ms, pred) if predictions else (acc, ms)
    return out
