#!/usr/bin/env python3
"""Per-thread CPU of the foreground tracker on the long forearm scene, and the critical path.

Answers: with OpenCV's pool at 1 thread (``StereoTrackingConfig.opencv_threads``, the default)
does the run still use a second core on an idle machine? Each view's per-frame calls
(``ForegroundViewTracker.observe`` and ``commit``) are timed with ``time.thread_time`` in the
thread that runs them (the left view in the session's thread, the right one in the
``fg-right-view`` worker); the session thread's total CPU is measured around the run. The
critical path of one pair on an idle machine with at least two cores is
``max(left observe, right observe) + max(left commit, right commit)`` plus the session thread's
own work between them (stereo choice, status, records, backward-pass bookkeeping); summed over
the pairs it estimates the wall time there (decoding runs in its own threads beside it; its CPU
is reported too). With OpenCV's pool on, part of each call's work runs in pool threads that
``thread_time`` does not see: the process CPU minus the measured threads shows it.

Usage: ``python bench/tracking_threads.py --videos DIR [--opencv-threads 1|none] [--repeats 2]``
(``DIR`` with ``left.*``/``right.*`` of the scene of ``bench_tracking.py --scenes arm-long``).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.sources import StereoSource, open_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_tracking_arm import LONG_SCENE, _scene

_calls: dict[tuple[str, int], list[float]] = defaultdict(list)   # (method, view) -> CPU per call


def _timed(name: str):
    orig = getattr(ForegroundViewTracker, name)

    def wrapper(self: ForegroundViewTracker, *a: object, **k: object) -> object:
        t = time.thread_time()
        try:
            return orig(self, *a, **k)
        finally:
            view = 1 if threading.current_thread().name.startswith("fg-right-view") else 0
            _calls[(name, view)].append(time.thread_time() - t)
    return wrapper


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--videos", type=Path, required=True)
    ap.add_argument("--opencv-threads", default="1")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    nt = None if args.opencv_threads == "none" else int(args.opencv_threads)
    _, angle, mono, room, late, _, n = LONG_SCENE
    sc = _scene(angle, mono, room, late, n)
    left, right = (next(args.videos.glob(f"{v}.*")) for v in ("left", "right"))
    for name in ("observe", "commit"):
        setattr(ForegroundViewTracker, name, _timed(name))
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sum(1 for _ in StereoSource(open_source(left), open_source(right)))
        td, cd = time.perf_counter() - t0, time.process_time() - c0
        _calls.clear()
        cfg = StereoTrackingConfig(segmentation="foreground", opencv_threads=nt)
        t0, c0, s0 = time.perf_counter(), time.process_time(), time.thread_time()
        track_stereo(StereoSource(open_source(left), open_source(right)), sc.rig, cfg)
        tt, ct, st = time.perf_counter() - t0, time.process_time() - c0, time.thread_time() - s0
        ol, orr = np.array(_calls[("observe", 0)]), np.array(_calls[("observe", 1)])
        cl, cr = np.array(_calls[("commit", 0)]), np.array(_calls[("commit", 1)])
        left_cpu, right_cpu = ol.sum() + cl.sum(), orr.sum() + cr.sum()
        own = st - left_cpu          # the session thread's work besides the left view
        crit = np.maximum(ol, orr).sum() + np.maximum(cl, cr).sum() + own
        print(f"{left.suffix} opencv_threads={nt}: decoding {td:.2f} s wall / {cd:.2f} s CPU; tracking "
              f"{tt:.2f} s wall / {ct:.2f} s CPU (process); session thread {st:.2f} s (left view "
              f"{left_cpu:.2f}, own {own:.2f}), right-view worker {right_cpu:.2f} s; not in these "
              f"threads (decoding, OpenCV pool) {ct - st - right_cpu:.2f} s; critical path "
              f"{crit:.2f} s = {100 * crit / (st + right_cpu):.0f} % of the two threads' CPU "
              f"({len(ol)} pairs); load {os.getloadavg()[0]:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
