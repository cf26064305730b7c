#!/usr/bin/env python3
"""Issue 12: do identical tracking runs give identical records? In one process, sides alternating.

Tracks each forearm scene of ``bench/bench_tracking_arm.py`` (60 pairs, the four codec/scene
videos) ``--repeats`` times per side, with ``parallel_views`` on and off, and compares every
run's records (status, the four image centres, xyz) bit for bit. Sides: ``old`` = the palm's
distance transform straight from OpenCV (before session 11's fix; its last bits depend on the
output buffer's address), ``new`` = :func:`capture.palm.exact_distance_transform` (the default).
Writes ``bench/results/tracking_repeat.md``.

Usage: ``python bench/check_tracking_repeat.py [--repeats 2] [--segmentations auto,foreground]``
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import trajsig.capture.palm as palm
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo
from trajsig.signature.atomic import atomic_write_text

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_tracking_arm as bta

ROOT = Path(__file__).resolve().parents[1]
EXACT = palm.exact_distance_transform


def records(left: Path, right: Path, rig: object, seg: str, parallel: bool) -> dict[str, np.ndarray]:
    """One run's records: status (N,), centres (N, 4) px, xyz (N, 3) m; ``used`` the tracker."""
    res = track_stereo(StereoSource(open_source(left), open_source(right)), rig,
                       StereoTrackingConfig(segmentation=seg, parallel_views=parallel))
    c = res.trajectory.columns
    return {"status": np.asarray(c["status"]).copy(),
            "centres": np.stack([np.asarray(c[k]) for k in ("u_left", "v_left", "u_right", "v_right")], 1),
            "xyz": res.trajectory.xyz.copy(), "used": np.array(res.segmentation)}


def digest(rec: dict[str, np.ndarray]) -> str:
    h = hashlib.sha1()
    for k in sorted(rec):
        h.update(np.ascontiguousarray(rec[k]).tobytes())
    return h.hexdigest()[:10]


def pairs_differing(runs: list[dict[str, np.ndarray]]) -> tuple[int, int]:
    """(pairs whose status differs in some run from the first, pairs whose centres differ at all)."""
    a = runs[0]
    st = np.zeros(len(a["status"]), bool)
    cen = np.zeros(len(a["status"]), bool)
    for b in runs[1:]:
        st |= a["status"] != b["status"]
        same = (a["centres"] == b["centres"]) | (np.isnan(a["centres"]) & np.isnan(b["centres"]))
        cen |= ~same.all(axis=1)
    return int(st.sum()), int(cen.sum())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="runs per side and parallel_views setting")
    ap.add_argument("--segmentations", default="auto,foreground")
    args = ap.parse_args()
    if args.repeats < 2:
        ap.error("--repeats must be at least 2")
    segs = args.segmentations.split(",")
    rows = []
    n = 60
    for name, angle, mono, room, late, codec in bta.SCENES:
        sc = bta._scene(angle, mono, room, late, n)
        with tempfile.TemporaryDirectory() as tmp:
            left, right = bta._write((sc.render(k) for k in range(n)), sc.rig.left.image_size, Path(tmp),
                                     codec, mono)
            for seg in segs:
                runs: dict[str, list[dict[str, np.ndarray]]] = {"old": [], "new": []}
                for _ in range(args.repeats):
                    for parallel in (True, False):
                        for side in ("old", "new"):
                            old = side == "old"
                            palm.exact_distance_transform = palm.opencv_distance_transform if old else EXACT
                            try:
                                runs[side].append(records(left, right, sc.rig, seg, parallel))
                            finally:
                                palm.exact_distance_transform = EXACT
                o, nw = runs["old"], runs["new"]
                same_nan = np.array_equal(np.isnan(o[0]["centres"]), np.isnan(nw[0]["centres"]))
                d = o[0]["centres"] - nw[0]["centres"]
                shift = float(np.nanmax(np.abs(d))) if same_nan and np.isfinite(d).any() else np.nan
                row = (name, codec, seg, str(nw[0]["used"]), len(o), len({digest(r) for r in o}),
                       *pairs_differing(o), len({digest(r) for r in nw}), *pairs_differing(nw),
                       int((o[0]["status"] != nw[0]["status"]).sum()), same_nan, shift)
                rows.append(row)
                print(*row, flush=True)
    lines = ["# Identical tracking runs (issue 12; `bench/check_tracking_repeat.py`)", "",
             f"OpenCV {cv2.__version__}; load average {os.getloadavg()[0]:.1f} at the end. Each forearm "
             f"scene of `bench/bench_tracking.py --scenes arm` ({n} pairs, automatic initialisation) "
             f"tracked {args.repeats} x with `parallel_views` on and {args.repeats} x off per side, sides "
             "alternating in one process. `old`: the palm's distance transform straight from OpenCV; `new`: "
             "`capture.palm.exact_distance_transform` (sqrt of the rounded squared distance).", "",
             "| scene | codec | segmentation (used) | runs per side | old: distinct record sets | "
             "old: pairs with a status differing | old: pairs with centres differing | "
             "new: distinct record sets | new: status differing | new: centres differing | "
             "old vs new: status differing | same NaN pattern | largest centre shift old vs new (px) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (name, codec, seg, used, k, od, ost, ocen, nd, nst, ncen, onst, nan_ok, shift) in rows:
        lines.append(f"| {name} | {codec} | {seg} ({used}) | {k} | {od} | {ost} | {ocen} | {nd} | {nst} | "
                     f"{ncen} | {onst} | {'yes' if nan_ok else 'no'} | {shift:.1e} |")
    atomic_write_text(ROOT / "bench" / "results" / "tracking_repeat.md", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
