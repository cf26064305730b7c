"""Benchmark: command-line start-up (issue 16, issue 10's first-run latency).

Wall time of, each as a fresh process:
  - ``trajsig --version`` and ``trajsig --help`` (lazy sub-command imports: no numpy, scipy, numba
    or cv2), against the anchor ``python -c pass`` (the interpreter's own start-up) in the same run;
  - ``trajsig describe traj.csv -o sig.npz`` of a demo-sized trajectory (150 samples, 25 Hz,
    1 mm noise: what ``trajsig demo`` tracks), warm (numba cache and .pyc files present) and
    cold (the project's __pycache__ folders, with their .pyc, .nbi and .nbc files, removed first);
and checks the output: the signature file is written and its κ matches the in-process
``describe()`` of the same trajectory.
Writes bench/results/startup.md. Run: python bench/bench_startup.py
"""

from __future__ import annotations

import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("calibration", "capture", "signature", "reproduce", "trajsig")
TRAJSIG = str(Path(sys.executable).with_name("trajsig"))


def _wall(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _median_wall(cmd: list[str], cwd: Path, runs: int) -> tuple[float, float]:
    times = [_wall(cmd, cwd) for _ in range(runs)]
    return statistics.median(times), min(times)


def _clear_caches() -> int:
    """Remove the project's __pycache__ folders (bytecode and numba cache); returns how many."""
    dirs = [d for pkg in PACKAGES for d in (ROOT / pkg).rglob("__pycache__")]
    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)
    return len(dirs)


def _demo_trajectory(path: Path) -> Trajectory:
    c = curves.brief_curve(n=150)
    t = np.arange(150) / 25.0
    x = 0.2 * c.xyz / np.ptp(c.xyz, axis=0).max()  # ~0.2 m across, like the demo's signing hand
    x = x + np.random.default_rng(0).normal(0.0, 1e-3, x.shape)
    traj = Trajectory(t, x)
    save_trajectory(traj, path)
    return traj


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="trajsig-startup-"))
    traj = _demo_trajectory(work / "traj.csv")
    describe_cmd = [TRAJSIG, "describe", "traj.csv", "-o", "sig.npz", "--force"]
    rows = []
    base = _median_wall([sys.executable, "-c", "pass"], work, 5)
    rows.append(("`python -c pass` (anchor: interpreter start-up)", *base, "—"))
    for flag in ("--version", "--help"):
        rows.append((f"`trajsig {flag}`", *_median_wall([TRAJSIG, flag], work, 5), "≤ 0.5 s"))
    colds = []
    for _ in range(2):
        n_dirs = _clear_caches()
        colds.append(_wall(describe_cmd, work))
    rows.append((f"`trajsig describe` cold ({n_dirs} __pycache__ folders removed before each run)",
                 statistics.median(colds), min(colds), "≤ 3 s"))
    _wall(describe_cmd, work)
    rows.append(("`trajsig describe` warm", *_median_wall(describe_cmd, work, 5), "≤ 1 s"))
    sig = load_signature(work / "sig.npz")
    ref = describe(traj)
    same = np.allclose(sig.kappa, ref.kappa, rtol=1e-9, atol=0.0, equal_nan=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# Command-line start-up (issue 16)", "",
        f"`python bench/bench_startup.py` on {platform.machine()}, Python {platform.python_version()}; "
        f"each a fresh process, wall time. Machine load average while measuring: {load:.1f} on "
        f"{os.cpu_count()} cores (shared: compare against the interpreter anchor of the same run).",
        "", "| command | median (s) | best (s) | target |", "| --- | ---: | ---: | --- |",
        *[f"| {name} | {med:.3f} | {best:.3f} | {target} |" for name, med, best, target in rows], "",
        f"Values: the written signature's κ {'equals' if same else 'DIFFERS FROM'} the in-process "
        f"describe() of the same trajectory ({len(sig)} samples).", "",
        "Cold = the project's bytecode and numba cache removed; the shared site-packages (numpy, "
        "scipy, numba, cv2) keep their bytecode, as in a venv after `pip install`.", "",
    ]
    shutil.rmtree(work, ignore_errors=True)
    path = ROOT / "bench" / "results" / "startup.md"
    path.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
