"""`trajsig demo` end to end: wall and CPU time per stage, recording and output sizes, peak memory.

Target (issue 6): the full demo completes in <= 10 minutes on this machine (2 cores, shared) and
its recording stays well under 100 MB. Runs the CLI in a fresh Python process (so numba
compilation and imports count, as on a fresh install) into a temporary directory, then reads
report.json. Writes ``bench/results/demo.md``. Run: ``python bench/bench_demo.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 600.0
TARGET_RRD_MB = 100.0


def _dir_size(p: Path) -> int:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="the quick demo (80 frames, 8 views)")
    args = ap.parse_args()
    exe = Path(sys.executable).parent / "trajsig"
    cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else ["-m", "trajsig.cli"]),
           "demo"] + (["--quick"] if args.quick else [])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        t0 = time.perf_counter()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        res = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, cwd=tmp)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if res.returncode != 0:
            print(res.stderr, file=sys.stderr)
            return 1
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        peak_mb = after.ru_maxrss / 1024.0
        rep = json.loads((out / "report.json").read_text())
        rrd_mb = (out / "demo.rrd").stat().st_size / 1e6
        total_mb = _dir_size(out) / 1e6
        rerun = str(Path(sys.executable).parent / "rerun")
        verify = subprocess.run([rerun, "rrd", "verify", str(out / "demo.rrd")], capture_output=True,
                                text=True)
    timings = {**rep["demo"]["timings_s"], **rep["timings_s"]}
    gt = rep["ground_truth"]
    lines = [
        f"# `trajsig demo`{' --quick' if args.quick else ''}: time, size, accuracy",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared with other jobs), Python "
        f"{platform.python_version()}. Fresh process (imports and numba compilation included).",
        f"Produced by `python bench/bench_demo.py{' --quick' if args.quick else ''}`.",
        "",
        "| figure | value | target |",
        "| --- | --- | --- |",
        f"| wall time | {wall:.1f} s | <= {TARGET_S:.0f} s |",
        f"| CPU time (user + sys) | {cpu:.1f} s | |",
        f"| peak memory (max RSS) | {peak_mb:.0f} MB | |",
        f"| demo.rrd | {rrd_mb:.1f} MB | < {TARGET_RRD_MB:.0f} MB |",
        f"| all outputs | {total_mb:.1f} MB | |",
        f"| `rerun rrd verify` | {'ok' if verify.returncode == 0 else 'FAILED'} | ok |",
        f"| frames / calibration views | {rep['demo']['frames']} / {rep['demo']['board_views']} | |",
        "",
        "Stage timings (s, wall, from report.json; `total` is the pipeline part, track to Rerun):",
        "",
        "| stage | s |",
        "| --- | --- |",
        *[f"| {k} | {v:.2f} |" for k, v in timings.items()],
        "",
        "Accuracy against the synthetic ground truth (report.json `calibration`, `ground_truth`):",
        "",
        "| figure | value |",
        "| --- | --- |",
        f"| stereo calibration RMS | {rep['calibration']['rms_stereo_px']:.3f} px |",
        f"| baseline error | {rep['calibration']['baseline_err_pct']:.3f} % |",
        f"| focal length error (left, right) | {rep['calibration']['focal_err_pct_left']:.3f} %, "
        f"{rep['calibration']['focal_err_pct_right']:.3f} % |",
        f"| 3-D tracking error RMS | {1000 * gt['tracking_3d_err_m']['rms']:.2f} mm |",
        f"| visible frames tracked | {100 * gt['visible_tracked_fraction']:.1f} % |",
        f"| smoothed 3-D error RMS | {1000 * gt['smoothed_3d_err_m']['rms']:.2f} mm |",
        f"| κ median relative error (interior / all samples) | "
        f"{100 * gt['signature']['kappa_rel_err_median']:.2f} % / "
        f"{100 * gt['signature']['kappa_rel_err_median_all']:.2f} % |",
        f"| speed median relative error | {100 * gt['signature']['speed_rel_err_median']:.2f} % |",
        f"| faithful reproduction vs truth, RMS | "
        f"{1000 * gt['reproduction']['faithful']['rep_3d_err_m']['rms']:.1f} mm |",
        "",
        "Reproductions against what each variant asks for (report.json `reproduction`):",
        "",
        "| variant | ū | aligned RMS (mm) | plain RMS (mm) |",
        "| --- | --- | --- | --- |",
    ]
    for name, v in rep["reproduction"].items():
        plain = f"{1000 * v['rms']:.1f}" if v.get("rms") is not None else "-"
        al = f"{1000 * v['aligned_rms']:.2f}" if v.get("aligned_rms") is not None else "-"
        ub = f"{v['ubar']:.3f}" if v.get("ubar") is not None else "-"
        lines.append(f"| {name} | {ub} | {al} | {plain} |")
    text = "\n".join(lines) + "\n"
    name = "demo_quick.md" if args.quick else "demo.md"
    (ROOT / "bench" / "results").mkdir(parents=True, exist_ok=True)
    (ROOT / "bench" / "results" / name).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
