"""Benchmark: command-line start-up (issue 16, issue 10's first-run latency).

Wall time of, each as a fresh process:
  - ``trajsig --version`` and ``trajsig --help`` (lazy sub-command imports: no numpy, scipy, numba
    or cv2), against the anchor ``python -c pass`` (the interpreter's own start-up) in the same run;
  - ``trajsig describe traj.csv -o sig.npz`` of a demo-sized trajectory (150 samples, 25 Hz,
    1 mm noise: what ``trajsig demo`` tracks), warm (numba cache and .pyc files present) and
    cold (the project's __pycache__ folders, with their .pyc, .nbi and .nbc files, removed first);
    and, interleaved with the warm run, warm without the project's bytecode, warm with two
    OpenBLAS threads, and warm with ``--pose frenet`` (no pose fit: the share of the default
    fitted pose);
and checks the output: the signature file is written and its κ matches the in-process
``describe()`` of the same trajectory.
Writes bench/results/startup.md. Run: python bench/bench_startup.py [--skip-cold] (--skip-cold:
leave the caches alone, e.g. while tests run from the same checkout).
"""

from __future__ import annotations

import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from trajsig.signature import curves
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.estimation.describe import describe
from trajsig.signature.signature_io import load_signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import save_trajectory

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("calibration", "capture", "signature", "reproduce", "trajsig")
TRAJSIG = str(Path(sys.executable).with_name("trajsig"))


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall s, CPU s of the child: user + system, all its threads)."""
    t0, c0 = time.perf_counter(), _children_cpu()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0, _children_cpu() - c0


def _median(cmd: list[str], cwd: Path, runs: int) -> tuple[float, float, float]:
    """(median wall, best wall, median CPU) over ``runs`` fresh processes."""
    return _summary([_run(cmd, cwd) for _ in range(runs)])


def _summary(got: list[tuple[float, float]]) -> tuple[float, float, float]:
    walls = [w for w, _ in got]
    return statistics.median(walls), min(walls), statistics.median(c for _, c in got)


def _clear_bytecode() -> None:
    """Remove the project's .pyc files only (the numba cache beside them stays)."""
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("__pycache__/*.pyc"):
            f.unlink(missing_ok=True)


def _warm_rows(describe_cmd: list[str], work: Path, runs: int) -> list[tuple[str, float, float, float, str]]:
    """The warm describe variants, interleaved round by round (the shared load hits each alike):
    with the project's bytecode (written by an untimed run that may write it: this machine sets
    PYTHONDONTWRITEBYTECODE=1, so no run writes .pyc files by itself), without it, with two
    OpenBLAS threads (its own default on 2 cores; the CLI sets one), and with ``--pose frenet``."""
    env = dict(os.environ)
    writes_pyc = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
    blas2 = {**env, "OPENBLAS_NUM_THREADS": "2"}
    with_pyc = {"warm": (describe_cmd, env), "blas2": (describe_cmd, blas2),
                "frenet": ([*describe_cmd, "--pose", "frenet"], env)}
    got: dict[str, list[tuple[float, float]]] = {k: [] for k in ("nopyc", *with_pyc)}
    for _ in range(runs):
        _clear_bytecode()
        got["nopyc"].append(_run(describe_cmd, work, env))
        _run(describe_cmd, work, writes_pyc)  # writes the bytecode (untimed)
        for key, (cmd, e) in with_pyc.items():
            got[key].append(_run(cmd, work, e))
    return [
        ("`trajsig describe` warm (numba cache and the project's bytecode present)",
         *_summary(got["warm"]), "≤ 1 s"),
        ("`trajsig describe` warm without the project's bytecode (every run compiles the project's "
         "modules, as under this machine's PYTHONDONTWRITEBYTECODE=1)", *_summary(got["nopyc"]), "—"),
        ("`trajsig describe` warm with OPENBLAS_NUM_THREADS=2 (OpenBLAS's own default here)",
         *_summary(got["blas2"]), "—"),
        ("`trajsig describe --pose frenet` warm (no pose fit, for comparison)",
         *_summary(got["frenet"]), "—"),
    ]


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
    runs = 7
    base = _median([sys.executable, "-c", "pass"], work, runs)
    rows.append(("`python -c pass` (anchor: interpreter start-up)", *base, "—"))
    for flag in ("--version", "--help"):
        rows.append((f"`trajsig {flag}`", *_median([TRAJSIG, flag], work, runs), "≤ 0.5 s"))
    if "--skip-cold" not in sys.argv[1:]:  # the cold runs delete this checkout's caches
        colds = []
        for _ in range(3):
            n_dirs = _clear_caches()
            colds.append(_run(describe_cmd, work))
        rows.append((f"`trajsig describe` cold ({n_dirs} __pycache__ folders removed before each run)",
                     statistics.median(w for w, _ in colds), min(w for w, _ in colds),
                     statistics.median(c for _, c in colds), "≤ 3 s"))
    rows += _warm_rows(describe_cmd, work, runs)
    sig = load_signature(work / "sig.npz")
    ref = describe(traj)
    same = np.allclose(sig.kappa, ref.kappa, rtol=1e-9, atol=0.0, equal_nan=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# Command-line start-up (issue 16)", "",
        f"`python bench/bench_startup.py` on {platform.machine()}, Python {platform.python_version()}; "
        f"each a fresh process; wall time (median and best) and the child's CPU time (user + system, "
        f"median). Machine load average at the end: {load:.1f} on {os.cpu_count()} cores (shared: "
        f"compare against the interpreter anchor of the same run; CPU time is less affected).",
        "", "| command | median wall (s) | best wall (s) | median CPU (s) | target (wall) |",
        "| --- | ---: | ---: | ---: | --- |",
        *[f"| {name} | {med:.3f} | {best:.3f} | {cpu:.3f} | {target} |"
          for name, med, best, cpu, target in rows], "",
        f"Values: the written signature's κ {'equals' if same else 'DIFFERS FROM'} the in-process "
        f"describe() of the same trajectory ({len(sig)} samples).", "",
        "Cold = the project's bytecode and numba cache removed; the shared site-packages (numpy, "
        "scipy, numba, cv2) keep their bytecode, as in a venv after `pip install`. The warm "
        "variants ran interleaved, one of each per round.", "",
    ]
    shutil.rmtree(work, ignore_errors=True)
    path = ROOT / "bench" / "results" / "startup.md"
    atomic_write_text(path, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
