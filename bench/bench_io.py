"""Benchmark: trajectory and signature CSV reading (vectorised, pyarrow) and writing (orjson + one
compiled pass, signature/csv_format.py), against the previous per-cell Python implementation (csv
module + float()) and the pyarrow writer (the fallback without orjson), and the reader's peak
memory per sample measured in a fresh process. Writes bench/results/io.md.

    python bench/bench_io.py [--rows N] [--memory-rows M]

Targets (issue 16/17): 10⁶ rows <= 1 s each way; memory linear, <= 400 bytes per sample.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory

OUT = Path(__file__).resolve().parent / "results" / "io.md"


def _trajectory(n: int) -> Trajectory:
    rng = np.random.default_rng(0)
    t = np.arange(n) / 30.0
    xyz = np.cumsum(rng.normal(0, 1e-3, (n, 3)), axis=0)
    xyz[rng.random(n) < 0.01] = np.nan  # 1 % lost samples (empty cells)
    return Trajectory(t, xyz)


def _signature(n: int) -> Signature:
    rng = np.random.default_rng(1)
    t = np.arange(n) / 30.0
    return Signature(t=t, kappa=rng.random(n) * 10, kappa_s=rng.normal(0, 5, n), tau=rng.normal(0, 3, n),
                     tau_s=rng.normal(0, 9, n), speed=rng.random(n), estimator="bench")


def _best(fn, repeat: int) -> float:
    """Best CPU time (all threads) of ``repeat`` calls, in s: the machine is shared, and wall time
    under load measures the other users; the wall times are reported too (:data:`WALL`)."""
    best = float("inf")
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        fn()
        best = min(best, time.process_time() - t0)
        WALL.append(time.perf_counter() - w0)
    return best


WALL: list[float] = []


def _old_write(traj: Trajectory) -> str:
    """The previous writer: repr() per cell in a Python loop."""
    out = io.StringIO()
    out.write("t,x,y,z,valid\n")
    cols = [traj.t, traj.xyz[:, 0], traj.xyz[:, 1], traj.xyz[:, 2]]
    for i in range(len(traj)):
        out.write(",".join("" if not np.isfinite(c[i]) else repr(float(c[i])) for c in cols)
                  + (",1\n" if np.isfinite(traj.xyz[i, 0]) else ",0\n"))
    return out.getvalue()


def _old_read(text: str) -> np.ndarray:
    """The previous reader: csv module, float() per cell."""
    rows = list(csv.reader(io.StringIO(text)))
    data = np.empty((len(rows) - 1, len(rows[0])))
    for i, row in enumerate(rows[1:]):
        for j, cell in enumerate(row):
            data[i, j] = float(cell) if cell.strip() else np.nan
    return data


_MEM_CHILD = """
import sys, numpy, pyarrow, pyarrow.csv
from trajsig.signature.trajectory_io import load_trajectory
def hwm():  # peak resident set of this process (kB -> bytes); reset by exec, unlike ru_maxrss
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
before = hwm()
tr = load_trajectory(sys.argv[1])
print(len(tr), before, hwm())
"""


def memory_per_sample(path: Path) -> tuple[int, float, float]:
    out = subprocess.run([sys.executable, "-c", _MEM_CHILD, str(path)], capture_output=True, text=True,
                         check=True).stdout.split()
    n, before, after = int(out[0]), float(out[1]), float(out[2])
    return n, (after - before) / n, after / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--old-rows", type=int, default=100_000, help="rows for the old implementation")
    ap.add_argument("--memory-rows", type=int, default=3_000_000)
    a = ap.parse_args()
    lines = ["# CSV file I/O (trajectory and signature files)", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
             f"load average {os.getloadavg()[0]:.1f} at start (the machine is shared; times are the best "
             "of 3).", "", "Command: `python bench/bench_io.py` "
             f"(--rows {a.rows} --old-rows {a.old_rows} --memory-rows {a.memory_rows})", "",
             "Times are CPU seconds (all threads; best of 3) -- wall time on an idle 2-core machine "
             "is about CPU / 2 for writing (formatted on both cores) and CPU for reading; the wall "
             "times measured here under load are listed after the table.", "",
             "| file | rows | write CPU s | read CPU s | write µs/row | read µs/row | size MB |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory() as d:
        dd = Path(d)
        traj, sig = _trajectory(a.rows), _signature(a.rows)
        pt, ps = dd / "traj.csv", dd / "sig.csv"
        for name, obj, path, save, load in (("trajectory t,x,y,z,valid", traj, pt, save_trajectory,
                                             load_trajectory),
                                            ("signature t,κ,κs,τ,τs,speed", sig, ps, save_signature,
                                             load_signature)):
            w = _best(lambda obj=obj, path=path, save=save: save(obj, path), 3)
            r = _best(lambda path=path, load=load: load(path), 3)
            lines.append(f"| {name} | {a.rows} | {w:.3f} | {r:.3f} | {1e6 * w / a.rows:.2f} | "
                         f"{1e6 * r / a.rows:.2f} | {path.stat().st_size / 1e6:.1f} |")
        from trajsig.signature.csv_io import _arrow_rows
        from trajsig.signature.trajectory_io import _csv_parts

        _, cols, flags = _csv_parts(traj)
        w_arrow = _best(lambda: _arrow_rows(cols, flags), 3)
        walls = ", ".join(f"{w:.2f}" for w in WALL)
        lines += ["", f"Wall times of those calls under the shared load (s, in order): {walls}."]
        lines += ["", f"The pyarrow writer (the previous one, now the fallback without orjson) on the same "
                  f"{a.rows} trajectory rows: {w_arrow:.3f} s CPU."]
        import orjson

        lines += [f"orjson {orjson.__version__}, pyarrow {__import__('pyarrow').__version__}."]
        back = load_trajectory(pt)
        exact = bool(np.array_equal(back.xyz, traj.xyz, equal_nan=True) and np.array_equal(back.t, traj.t))
        bs = load_signature(ps)
        exact &= all(np.array_equal(getattr(bs, c), getattr(sig, c), equal_nan=True)
                     for c in ("t", "kappa", "kappa_s", "tau", "tau_s", "speed"))
        small = _trajectory(a.old_rows)
        text = _old_write(small)
        w_old = _best(lambda: _old_write(small), 1)
        r_old = _best(lambda: _old_read(text), 1)
        ps_small = dd / "small.csv"
        w_new = _best(lambda: save_trajectory(small, ps_small), 3)
        r_new = _best(lambda: load_trajectory(ps_small), 3)
        lines += [f"Round trip exact (trajectory and signature, every float64 bit, NaN = lost): {exact}.", "",
                  f"Previous per-cell implementation on {a.old_rows} trajectory rows: write {w_old:.3f} s, "
                  f"read {r_old:.3f} s; vectorised on the same rows: write {w_new:.4f} s, read {r_new:.4f} s "
                  f"(×{w_old / w_new:.0f} and ×{r_old / r_new:.0f}).", ""]
        big = dd / "big.csv"
        save_trajectory(_trajectory(a.memory_rows), big)
        n, delta, total = memory_per_sample(big)
        lines += [f"Peak memory reading {n} trajectory rows ({big.stat().st_size / 1e6:.0f} MB) in a fresh "
                  f"process: +{delta:.0f} bytes per sample over the interpreter with numpy and pyarrow "
                  f"loaded ({total:.0f} bytes per sample counting the whole process' peak RSS). "
                  "Target <= 400.", ""]
    atomic_write_text(OUT, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
