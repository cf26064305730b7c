#!/usr/bin/env python3
"""``trajsig batch`` on Dask: speed-up, per-task overhead, worker memory, a 10 000-recording
estimate; and describing the MSR/Auslan manifests serially vs on 2 workers.

1. Renders ``--recordings`` synthetic stereo recordings (the demo's scene generator,
   ``trajsig.demo.hand_scene`` + ``write_videos``, seeds 0..N-1, the true rig; cached in
   ``--cache``), then times ``trajsig.batch.run_batch`` on them with 1 and with 2 local workers
   (fresh output folder each, default ``trajsig run`` options, so a Rerun recording each), and
   checks that both give byte-identical ``sig.npz`` files.
2. Per-task overhead: the same cluster's round trip for no-op tasks carrying the same arguments
   (scheduling + serialisation), against the mean time of one recording.
3. Worker memory: each row carries its worker's resident set size after the task.
4. ``--manifests``: ``trajsig import msr|auslan`` manifests, described with
   ``describe_for_class`` serially and with ``trajsig.distributed.map_ordered`` on 2 workers.

Writes ``bench/results/batch.md``. Usage:
``python bench/bench_batch.py [--recordings 8] [--frames 40] [--manifests M.csv ...]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def render(cache: Path, n: int, frames: int) -> tuple[list[Any], float]:
    """``n`` recordings (left.avi, right.avi, shared rig.yaml) in ``cache``; seconds spent."""
    from trajsig.calibration.rig_io import save_rig

    from trajsig.batch import recording
    from trajsig.demo import DemoConfig, hand_scene, make_rig, write_videos

    t0 = time.perf_counter()
    cache.mkdir(parents=True, exist_ok=True)
    cfg0 = DemoConfig.quick(n_frames=frames, duration=frames / 25.0 * 1.25, occlusion=None)
    rig = make_rig(cfg0)
    if not (cache / "rig.yaml").exists():
        save_rig(rig, cache / "rig.yaml")
    recs = []
    shapes = ("spiral", "loop", "figure8", "s", "w")
    for k in range(n):
        d = cache / f"rec{k:02d}"
        if not (d / "right.avi").exists():
            d.mkdir(exist_ok=True)
            cfg = DemoConfig.quick(seed=k, n_frames=frames, duration=frames / 25.0 * 1.25, occlusion=None,
                                   shape=shapes[k % len(shapes)])
            write_videos(hand_scene(rig, cfg), d, cfg.fps)
        recs.append(recording(f"rec{k:02d}", d / "left.avi", d / "right.avi", cache / "rig.yaml"))
    return recs, time.perf_counter() - t0


def _noop(item: Any, *args: Any) -> int:
    return os.getpid()


def time_batch(recs: list[Any], workers: int, out: Path) -> dict[str, Any]:
    from trajsig.batch import run_batch
    from trajsig.distributed import ClusterOptions

    t0 = time.perf_counter()
    s = run_batch(recs, out, cluster=ClusterOptions(workers=workers))
    wall = time.perf_counter() - t0
    assert s.ok, [r["error"] for r in s.rows if r["status"] == "error"]
    return {"wall": wall, "rows": s.rows, "task_seconds": [r["seconds"] for r in s.rows]}


def task_overhead(recs: list[Any], workers: int, n_tasks: int) -> dict[str, float]:
    """Cluster start, worker warm-up and the no-op round trip with batch's real arguments."""
    from trajsig.batch import input_stamp, run_options, settings_digest, warm_up
    from trajsig.distributed import ClusterOptions, dask_client, stream_tasks

    opts = run_options()
    items = [(recs[i % len(recs)], input_stamp(recs[i % len(recs)], opts)) for i in range(n_tasks)]
    t0 = time.perf_counter()
    with dask_client(ClusterOptions(workers=workers)) as client:
        t_start = time.perf_counter() - t0
        t1 = time.perf_counter()
        client.run(warm_up)
        t_warm = time.perf_counter() - t1
        list(stream_tasks(client, _noop, items[:workers], opts, "/nonexistent", settings_digest(opts)))
        t2 = time.perf_counter()
        n = sum(1 for _ in stream_tasks(client, _noop, items, opts, "/nonexistent", settings_digest(opts)))
        per_task = (time.perf_counter() - t2) / n
    return {"cluster_start": t_start, "warm_up": t_warm, "per_task": per_task}


def _describe_one(path: str) -> int:
    from trajsig.signature.classes.classify import describe_for_class
    from trajsig.signature.trajectory_io import load_trajectory

    try:
        return len(describe_for_class(load_trajectory(path), {}))
    except ValueError:
        return -1


def bench_describe(manifest: Path) -> dict[str, Any]:
    from trajsig.distributed import ClusterOptions, map_ordered
    from trajsig.importers import read_manifest

    paths = [str(e.resolve()) for e in read_manifest(manifest)]
    t0 = time.perf_counter()
    serial = map_ordered(_describe_one, paths)  # options=None: in this process
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    par = map_ordered(_describe_one, paths, options=ClusterOptions(workers=2))
    t_par = time.perf_counter() - t0
    assert par == serial
    return {"n": len(paths), "serial": t_serial, "two_workers": t_par,
            "described": sum(1 for v in serial if v > 0)}


def loadavg() -> str:
    try:
        return " / ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover
        return "?"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--recordings", type=int, default=8)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--noop-tasks", type=int, default=200)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "trajsig-bench-batch")
    ap.add_argument("--manifests", type=Path, nargs="*", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "batch.md")
    a = ap.parse_args(argv)

    load_before = loadavg()
    recs, t_render = render(a.cache, a.recordings, a.frames)
    print(f"rendered/cached {len(recs)} recordings in {t_render:.1f} s", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        r1 = time_batch(recs, 1, Path(tmp) / "w1")
        print(f"1 worker: {r1['wall']:.1f} s", file=sys.stderr)
        r2 = time_batch(recs, 2, Path(tmp) / "w2")
        print(f"2 workers: {r2['wall']:.1f} s", file=sys.stderr)
        same = all((Path(tmp) / "w1" / r.name / "sig.npz").read_bytes()
                   == (Path(tmp) / "w2" / r.name / "sig.npz").read_bytes() for r in recs)
    ov = task_overhead(recs, 2, a.noop_tasks)
    print(f"overhead: {ov}", file=sys.stderr)
    load_after = loadavg()
    write_report(a, argv, recs, r1, r2, same, ov, [], load_before, load_after)  # kept if cut short
    desc = []
    for m in a.manifests:
        desc.append((m, bench_describe(m)))
        print(f"describe {m}: {desc[-1][1]}", file=sys.stderr)
        write_report(a, argv, recs, r1, r2, same, ov, desc, load_before, loadavg())
    return 0


def write_report(a: argparse.Namespace, argv: list[str] | None, recs: list[Any], r1: dict[str, Any],
                 r2: dict[str, Any], same: bool, ov: dict[str, float], desc: list[tuple[Path, Any]],
                 load_before: str, load_after: str) -> None:
    """bench/results/batch.md from the measurements so far."""

    t1 = r1["task_seconds"]
    t_rec = statistics.median(t1[1:]) if len(t1) > 1 else t1[0]  # the first task also warms up
    speedup = r1["wall"] / r2["wall"]
    fixed = ov["cluster_start"] + ov["warm_up"]
    mem: dict[int, list[float]] = {}
    for r in sorted(r2["rows"], key=lambda r: r["name"]):
        mem.setdefault(int(r["worker_pid"]), []).append(float(r["worker_rss_mb"]))

    def estimate(n: int, w: int) -> float:
        return fixed + -(-n // w) * t_rec + n * ov["per_task"] / max(1, min(w, 2))

    lines = [
        "# `trajsig batch` on Dask (`bench/bench_batch.py`)",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores **shared with ~8 other engineers' jobs "
        f"running at the same time** (load average {load_before} before, {load_after} after; "
        "1/5/15 min), Python " + platform.python_version() + ". Timings on a loaded machine are "
        "noisy and slower than on an idle one; the ratios matter more than the seconds.",
        "",
        f"Input: {len(recs)} synthetic stereo recordings, {a.frames} frame pairs each at 768x576 "
        "(the demo's scene generator, seeds 0.., shapes spiral/loop/figure8/s/w, MJPG AVI), the "
        "true rig; default `trajsig run` options (wavelet smoothing, polyfit, faithful reproduction, "
        "a Rerun recording per row). Command: `python bench/bench_batch.py "
        + " ".join(argv if argv is not None else sys.argv[1:]) + "`.",
        "",
        "## Speed-up",
        "",
        "| workers | wall (s) | recordings/min | speed-up |",
        "| --- | --- | --- | --- |",
        f"| 1 | {r1['wall']:.1f} | {60 * len(recs) / r1['wall']:.1f} | 1.00 |",
        f"| 2 | {r2['wall']:.1f} | {60 * len(recs) / r2['wall']:.1f} | {speedup:.2f} |",
        "",
        f"Target >= 1.6x: {'met' if speedup >= 1.6 else 'NOT met'} ({speedup:.2f}x). sig.npz byte-identical "
        f"between the 1- and 2-worker runs: {'yes' if same else 'NO'}. Wall time includes starting the "
        "LocalCluster and each worker's imports.",
        "",
        "## Per-task overhead",
        "",
        f"- one recording (median task time, 1 worker, first task excluded): {t_rec:.2f} s; first task "
        f"{t1[0]:.2f} s (imports and first calls in a fresh worker)",
        f"- no-op task round trip with batch's real arguments (recording, options, input stamp), "
        f"{a.noop_tasks} tasks on 2 workers: {1000 * ov['per_task']:.1f} ms per task = "
        f"{100 * ov['per_task'] / t_rec:.2f} % of a recording (target <= 5 %: "
        f"{'met' if ov['per_task'] / t_rec <= 0.05 else 'NOT met'})",
        f"- once per batch: LocalCluster start {ov['cluster_start']:.1f} s, worker warm-up (imports, "
        f"`client.run(warm_up)`) {ov['warm_up']:.1f} s",
        "",
        "## Worker memory (resident set after each task, 2 workers)",
        "",
        "| worker | tasks | RSS after each task (MB) |",
        "| --- | --- | --- |",
    ]
    for i, (_pid, v) in enumerate(sorted(mem.items())):
        lines.append(f"| {i} | {len(v)} | {', '.join(f'{x:.0f}' for x in v)} |")
    growth = max((v[-1] - v[0]) for v in mem.values() if v)
    lines += [
        "",
        f"Largest growth from a worker's first to its last task: {growth:.0f} MB (flat = memory does not "
        "grow with the number of recordings: each task streams its videos and keeps nothing).",
        "",
        "## Scale estimate: 10 000 recordings",
        "",
        "T(N, W) = cluster start + warm-up + ceil(N / W) x (one recording) + N x (per-task round trip) "
        "/ min(W, 2), with the figures measured above (the scheduler handles tasks one at a time; the "
        "round trip measured here already overlaps two workers).",
        "",
        "| workers | estimated wall time | limit |",
        "| --- | --- | --- |",
    ]
    for w in (1, 8, 64):
        t = estimate(10_000, w)
        sched = 10_000 * ov["per_task"]
        limit = ("compute (one core per recording)" if w < 8 else
                 f"compute; scheduler busy {sched:.0f} s in all ({100 * sched / t:.1f} %); reading "
                 f"{w} x 2 videos at once from the shared file system")
        lines.append(f"| {w} | {t / 3600:.2f} h ({t:.0f} s) | {limit} |")
    mb = sum((Path(r.left).stat().st_size + Path(r.right).stat().st_size) for r in recs) / len(recs) / 2**20
    lines += [
        "",
        f"I/O: each recording here reads {mb:.1f} MB of video and writes its folder (with run.rrd); at "
        f"64 workers that is {64 * mb / t_rec:.0f} MB/s of reads, well within a local disk but worth "
        "checking on a network file system. Real recordings are longer (150-500 frames): the per-recording "
        "time grows linearly with the frames (tracking dominates), the per-task overhead does not, so its "
        "share only shrinks. The driver appends and fsyncs one batch.csv line per finished recording "
        "(about a millisecond), far below the rate at which 64 workers finish recordings.",
        "",
    ]
    if desc:
        lines += ["## Describing many trajectories (`learn`/`classify` style): serial vs Dask", "",
                  "`describe_for_class` (polyfit, default options) on every trajectory of an imported "
                  "manifest; Dask: `trajsig.distributed.map_ordered`, 2 local workers, 4 chunks per "
                  "worker, cluster start included.", "",
                  "| manifest | trajectories | described | serial (s) | 2 workers (s) | faster |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for m, d in desc:
            faster = "serial" if d["serial"] <= d["two_workers"] else "2 workers"
            lines.append(f"| {m.parent.name}/{m.name} | {d['n']} | {d['described']} | {d['serial']:.1f} | "
                         f"{d['two_workers']:.1f} | {faster} |")
        lines += ["", "`map_ordered(..., options=None)` (serial, in process) stays the default; pass "
                  "`ClusterOptions(...)` where the measurement above says it pays.", ""]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
