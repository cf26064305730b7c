"""Benchmark: the fixed cost of ``describe()`` and its scaling in N (issue 16).

Measures, on a noisy helix, the default ``describe()`` (automatic window choice):
  - a 200-sample curve (1.5 turns in 6 s, noise 5e-4 × extent), warm (median of repeated
    calls, CPU and wall), against the anchor invariants-py 0.3.9 (its arc-length OCP, when it
    is installed in this venv; otherwise the figure measured for issue 16 is quoted);
  - the same call cold: a fresh interpreter with the project's bytecode removed and an empty
    NUMBA_CACHE_DIR, import + first call, then a second call;
  - N = 100 … 10⁶: time per sample (linear in N: per-sample cost within 2× over the range;
    one call each from 10⁵ up). The helix grows with N at a fixed sample spacing and noise
    level (1.5 turns and 6 s per 200 samples, σ = 5e-4 × the extent of the 200-sample helix),
    so every N has the same local signal-to-noise ratio and the same expected accuracy;
  - peak traced memory per sample (tracemalloc) at 10⁵ samples;
  - non-uniform timestamps (±20 % jitter), window 9, 2·10⁵ samples (the bench_polyfit case);
    and describe() on jittered times at 2·10³, 2·10⁴, 2·10⁵ samples (window 9) and 2·10³ (automatic
    window) with the numpy local fits against the compiled per-window kernels
    (``local_fit_kernels.ENABLED``), the calls alternating;
  - the cost of the standard errors (issue 13: at most +20 %): the same calls with
    ``describe.STANDARD_ERRORS = False``, alternating with and without (median CPU of each), on
    the scaled helix at N = 200, 2000, 2·10⁴, 10⁵, 10⁶ (default automatic window), and on
    jittered timestamps (the automatic window at 2000; window 9 at 2·10⁴);
and checks the values: κ, τ against the analytic helix (median relative error) at every N.
Writes bench/results/describe_speed.md. Run: python bench/bench_describe_speed.py
(``--se-only``: only the standard-error table, replaced in the existing file; ``--uniform``: only
the uniform section, from the 200-sample rows to the memory line, replaced likewise;
``--nonuniform-target``: only the table of describe() on jittered times at 2·10⁴ and 2·10⁵
samples, window 9 and automatic, and 10⁶ automatic, with and without the standard errors).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np
from trajsig.signature import curves
from trajsig.signature.atomic import atomic_write_text
from trajsig.signature.estimation import describe as describe_module
from trajsig.signature.estimation import local_fit_kernels
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.trajectory import Trajectory

KAPPA_TOL = 1.5e-2
"""Median |κ error| / max κ accepted at every N (issue 2's accuracy target)."""
TAU_TOL = 3e-2
INVARIANTS_PY_FIGURE = "4.4–5.4 s (issue 16, same machine, shared)"


def _helix(n: int, seed: int = 1, jitter: float = 0.0) -> tuple[Trajectory, curves.CurveTruth]:
    """A helix of ``n`` samples spread over a fixed length (denser with n), noise 5e-4 × extent."""
    c = curves.helix(n=n)
    rng = np.random.default_rng(seed)
    x = c.xyz + rng.normal(0.0, 5e-4 * extent(c.xyz), c.xyz.shape)
    t = c.t
    if jitter:
        dt = float(np.median(np.diff(t)))
        t = t + rng.uniform(-jitter, jitter, n) * dt
    return Trajectory(t, x), c


SEGMENT = 200
"""Samples per 1.5 turns (6 s) of the scaled helix; its extent sets the noise level."""


def _scaled_helix(n: int, seed: int = 1, jitter: float = 0.0) -> tuple[Trajectory, curves.CurveTruth]:
    """A helix of ``n`` samples at the spacing and noise of the 200-sample one: 1.5 turns and
    6 s per 200 samples, uniform speed, σ = 5e-4 × the extent of one 200-sample piece; with
    ``jitter`` the timestamps move by up to ± that × Δt and the positions are the helix's at
    those times (its κ, τ are constant, so the truth does not move)."""
    k = n / SEGMENT
    turns, duration = 1.5 * k, 6.0 * k
    c = curves.helix(n=n, turns=turns, duration=duration, beta=0.0)
    sigma = 5e-4 * extent(curves.helix(n=SEGMENT, beta=0.0).xyz)
    rng = np.random.default_rng(seed)
    t, xyz = c.t, c.xyz
    if jitter:
        t = t + rng.uniform(-jitter, jitter, n) * float(np.median(np.diff(t)))
        ph = 2 * np.pi * turns * t / duration  # uniform speed: the parameter is linear in time
        xyz = np.column_stack([2.0 * np.cos(ph), 2.0 * np.sin(ph), 0.5 * ph])
    return Trajectory(t, xyz + rng.normal(0.0, sigma, xyz.shape)), c


COLD_SCRIPT = """
import time
t0 = time.perf_counter()
c0 = time.process_time()
import numpy as np
from trajsig.signature.estimation.describe import describe
from trajsig.signature.trajectory import Trajectory
t1 = time.perf_counter()
c1 = time.process_time()
rng = np.random.default_rng(1)
p = np.linspace(0.0, 3 * np.pi, 200)
xyz = np.column_stack([2 * np.cos(p), 2 * np.sin(p), 0.5 * p])
tr = Trajectory(np.linspace(0.0, 6.0, 200), xyz + rng.normal(0.0, 5e-4 * 6.0, xyz.shape))
c2 = time.process_time()
t2 = time.perf_counter()
describe(tr)
t3 = time.perf_counter()
c3 = time.process_time()
describe(tr)
t4 = time.perf_counter()
print(t1 - t0, t3 - t2, (t1 - t0) + (t3 - t2), (c1 - c0) + (c3 - c2), t4 - t3)
"""
"""A fresh interpreter: import describe (numpy and the project only), then describe a
200-sample noisy helix (built with numpy, not signature.curves, whose scipy import is not
describe's) twice."""


PROJECT_PACKAGES = ("calibration", "capture", "reproduce", "signature", "trajsig")
"""The repository's source folders whose bytecode a cold run removes."""


def _cold_runs(reps: int = 3) -> list[list[float]]:
    """[import of describe s, first describe s, both (wall), both (CPU), second describe s] per fresh
    interpreter: the project's bytecode (*.pyc below its source folders) removed, an empty
    NUMBA_CACHE_DIR; installed packages keep theirs, as after an install."""
    root = Path(__file__).resolve().parents[1]
    runs = []
    for _ in range(reps):
        for pkg in PROJECT_PACKAGES:
            for pyc in (root / pkg).rglob("__pycache__/*.pyc"):
                pyc.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory() as nbc:
            env = dict(os.environ, NUMBA_CACHE_DIR=nbc)
            out = subprocess.run([sys.executable, "-c", COLD_SCRIPT], env=env, check=True,
                                 capture_output=True, text=True).stdout
        runs.append([float(v) for v in out.split()])
    return runs


def _errors(sig, c: curves.CurveTruth) -> tuple[float, float]:
    scale = float(np.abs(c.kappa).max())
    ek = float(np.nanmedian(np.abs(sig.kappa - c.kappa))) / scale
    et = float(np.nanmedian(np.abs(sig.tau - c.tau))) / max(float(np.abs(c.tau).max()), scale)
    return ek, et


def _time_calls(fn, budget: float, min_calls: int = 3) -> tuple[float, float, int, object]:
    """(median wall s, median CPU s, calls, last result) over repeated calls for about
    ``budget`` seconds."""
    walls, cpus = [], []
    start = time.perf_counter()
    while len(walls) < min_calls or time.perf_counter() - start < budget:
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), len(walls), res


def _invariants_py_anchor(traj: Trajectory) -> str:
    """Wall time of invariants-py's arc-length OCP on the same curve, if it is installed."""
    try:
        from invariants_py.calculate_invariants.opti_calculate_vector_invariants_position import (
            OCP_calc_pos,
        )
    except ImportError:
        return f"not installed here; figure from the issue: {INVARIANTS_PY_FIGURE}"
    t0 = time.perf_counter()
    ocp = OCP_calc_pos(window_len=len(traj), bool_unsigned_invariants=False, rms_error_traj=1e-3)
    ocp.calculate_invariants(traj.xyz, float(np.median(np.diff(traj.t))))
    return f"{time.perf_counter() - t0:.2f} s (this run)"


SE_CASES = (
    # (label, N, jitter, describe keywords, rounds): uniform times with the automatic window at
    # every N, then non-uniform times
    ("uniform", 200, 0.0, {}, 40), ("uniform", 2000, 0.0, {}, 15), ("uniform", 20_000, 0.0, {}, 7),
    ("uniform", 100_000, 0.0, {}, 5), ("uniform", 1_000_000, 0.0, {}, 5),
    ("±20 % jitter", 2000, 0.2, {}, 5),
    ("±20 % jitter, window 9", 20_000, 0.2, {"window": 9, "degree": 6}, 7),
    ("±20 % jitter, window 15", 20_000, 0.2, {"window": 15, "degree": 6}, 7),
)
"""The standard-error cost cases of :func:`_se_cost_rows`."""
SE_WARMUP = 4
"""Calls of each case before the timed ones: the window tables and weights are cached after the
first, and where numba already runs (from the 10⁵-sample rows on: the τ smoothing kernel) the
standard errors' compiled loops are rented from the 4th call at 10⁵ samples on
(:mod:`signature.estimation.se_kernel_rule`), so that the table shows warm calls."""


def _se_cost_rows() -> list[str]:
    """Table rows: median CPU of describe() with and without the standard errors, the calls
    alternating (so that a change of machine load hits both alike), the share added, and the
    CPU of the standard-error call itself (``uncertainty.standard_errors``) within the calls with."""
    rows = []
    own: list[float] = []
    inner = describe_module.standard_errors

    def timed(*args: object, **kw: object) -> np.ndarray:
        c0 = time.process_time()
        try:
            return inner(*args, **kw)
        finally:
            own.append(time.process_time() - c0)

    for label, n, jitter, kw, rounds in SE_CASES:
        tr, _ = _scaled_helix(n, jitter=jitter)
        for _ in range(SE_WARMUP):  # warm-up: cached window tables and weights, the loops' rental
            describe(tr, **kw)
        cpu: dict[bool, list[float]] = {True: [], False: []}
        own.clear()
        try:
            describe_module.standard_errors = timed
            for _ in range(rounds):
                for se in (True, False):
                    describe_module.STANDARD_ERRORS = se
                    c0 = time.process_time()
                    describe(tr, **kw)
                    cpu[se].append(time.process_time() - c0)
        finally:
            describe_module.STANDARD_ERRORS = True
            describe_module.standard_errors = inner
        with_se, without = statistics.median(cpu[True]), statistics.median(cpu[False])
        se_own = statistics.median(own)
        rows.append(f"| {label} | {n} | {with_se * 1e3:.2f} | {without * 1e3:.2f} | "
                    f"{100 * (with_se / without - 1):+.0f} % | {se_own * 1e3:.2f} | "
                    f"{100 * se_own / without:.0f} % | {rounds} |")
    return rows


SE_TABLE_HEAD = "Standard errors (issue 13: they may add at most 20 % to describe time)"


def _section(intro: str, load_before: float, columns: str, align: str, rows: list[str]) -> list[str]:
    """A table section of the results file: ``intro`` and the load before / now, then the table
    with header ``columns`` and alignment row ``align``."""
    return [f"{intro}Load average before / after: {load_before:.1f} / {os.getloadavg()[0]:.1f} on "
            f"{os.cpu_count()} cores.", "", columns, align, *rows, ""]


def _se_table(rows: list[str], load_before: float) -> list[str]:
    """The standard-error section of the results file."""
    return _section(
        f"{SE_TABLE_HEAD}: median CPU of describe() with and without them (``STANDARD_ERRORS``), "
        "the calls alternating, and the CPU of the standard-error call itself "
        "(``uncertainty.standard_errors``) within the calls with them, relative to describe() "
        "without; scaled helix, default window unless stated. ", load_before,
        "| times | N | with SE (ms CPU) | without (ms CPU) | added | SE call (ms CPU) | SE call / without "
        "| calls each |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |", rows)


def _replace_section(head: str, table: list[str]) -> None:
    """Replace the section starting with the line ``head`` (its text and table, up to the line
    after the table) in the results file by ``table``; the rest of the file is kept."""
    path = Path(__file__).parent / "results" / "describe_speed.md"
    lines = path.read_text().split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith(head))
    end = next(i for i in range(start + 2, len(lines)) if not lines[i].startswith("|"))
    atomic_write_text(path, "\n".join(lines[:start] + table[:-1] + lines[end:]))
    print("\n".join(table))


def se_only() -> None:
    """``--se-only``: re-measure only the standard-error table and replace it in the results
    file (the rest of the file, from its last full run, is kept)."""
    load = os.getloadavg()[0]
    _replace_section(SE_TABLE_HEAD, _se_table(_se_cost_rows(), load))


NONUNIFORM_CASES = (
    # (N, describe keywords, rounds)
    (2000, {"window": 9, "degree": 6}, 5), (20_000, {"window": 9, "degree": 6}, 3),
    (200_000, {"window": 9, "degree": 6}, 1), (2000, {}, 3),
)
"""The numpy-against-compiled cases of :func:`_nonuniform_rows` (±20 % jitter)."""


def _nonuniform_rows() -> list[str]:
    """Table rows: median CPU of describe() on jittered times with the numpy local fits and with
    the compiled kernels (both warm; the calls alternating), and the values' largest difference
    relative to each channel's scale."""
    rows = []
    local_fit_kernels.fits_kernel.compiled()  # numba's import and cached load: not in the timings
    local_fit_kernels.weights_kernel.compiled()
    for n, kw, rounds in NONUNIFORM_CASES:
        tr, c = _scaled_helix(n, jitter=0.2)
        cpu: dict[bool, list[float]] = {True: [], False: []}
        sigs = {}
        try:
            for _ in range(rounds):
                for jit in (False, True):
                    local_fit_kernels.ENABLED = jit
                    c0 = time.process_time()
                    sigs[jit] = describe(tr, **kw)
                    cpu[jit].append(time.process_time() - c0)
        finally:
            local_fit_kernels.ENABLED = True
        diff = max(float(np.nanmax(np.abs(getattr(sigs[True], f) - getattr(sigs[False], f))))
                   / float(np.nanmax(np.abs(getattr(sigs[False], f))))
                   for f in ("kappa", "tau", "kappa_s", "tau_s", "kappa_se", "tau_se"))
        a, b = statistics.median(cpu[False]), statistics.median(cpu[True])
        ek, et = _errors(sigs[True], c)
        label = "window 9" if kw else "automatic window"
        rows.append(f"| {n} | {label} | {a:.3f} | {b:.3f} | {n / a / 1e6:.3f} | {n / b / 1e6:.3f} | "
                    f"{a / b:.1f}× | {diff:.1e} | {ek:.2e}, {et:.2e} | {rounds} |")
    return rows


NONUNIFORM_TARGET_CASES = (
    # (N, describe keywords, rounds)
    (20_000, {"window": 9, "degree": 6}, 3), (20_000, {}, 2),
    (200_000, {"window": 9, "degree": 6}, 3), (200_000, {}, 3), (1_000_000, {}, 1),
)
"""The cases of :func:`_nonuniform_target_rows` (issue 16: ≥ 1 M samples/s on jittered times)."""
NONUNIFORM_TARGET_HEAD = "Non-uniform timestamps, the issue-16 target (≥ 1 M samples/s)"


def _nonuniform_target_rows() -> list[str]:
    """Table rows: median CPU and wall of describe() on the ±20 % jittered scaled helix with and
    without the standard errors (the calls alternating, after one warm call), M samples/s."""
    rows = []
    for n, kw, rounds in NONUNIFORM_TARGET_CASES:
        tr, c = _scaled_helix(n, jitter=0.2)
        describe(tr, **kw)  # warm: compiled kernels loaded, tables cached
        cpu: dict[bool, list[float]] = {True: [], False: []}
        wall: dict[bool, list[float]] = {True: [], False: []}
        try:
            for _ in range(rounds):
                for se in (True, False):
                    describe_module.STANDARD_ERRORS = se
                    w0, c0 = time.perf_counter(), time.process_time()
                    sigs = describe(tr, **kw)
                    cpu[se].append(time.process_time() - c0)
                    wall[se].append(time.perf_counter() - w0)
                    if se:  # without them τ is masked as uncertain everywhere
                        sig = sigs
        finally:
            describe_module.STANDARD_ERRORS = True
        ek, et = _errors(sig, c)
        label = "window 9" if kw else "automatic window"
        cells = []
        for se in (True, False):
            a, b = statistics.median(cpu[se]), statistics.median(wall[se])
            cells.append(f"{a:.3f} | {b:.3f} | **{n / a / 1e6:.3f}**")
        rows.append(f"| {n} | {label} | {' | '.join(cells)} | {ek:.2e}, {et:.2e} | {rounds} |")
    return rows


def _nonuniform_target_table(rows: list[str], load_before: float) -> list[str]:
    """The section of :func:`_nonuniform_target_rows` in the results file."""
    return _section(
        f"{NONUNIFORM_TARGET_HEAD}: describe() on the scaled helix with ±20 % jittered times, "
        "window 9 (degree 6) and the automatic window, with and without the standard errors "
        "(``STANDARD_ERRORS``; the calls alternating, medians), M samples/s from the CPU time; "
        "κ, τ errors of the calls with them. ", load_before,
        "| N | window | with SE (s CPU) | (s wall) | M/s | without SE (s CPU) | (s wall) | M/s "
        "| κ, τ err | calls each |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |", rows)


UNIFORM_FIRST = "- 200 samples, warm"
"""The first line of the uniform section (:func:`_uniform_section`) in the results file."""
UNIFORM_LAST = "Peak traced memory"
"""... and its last line."""


STEADY_MAX_CALLS = 20_000
"""At most this many 200-sample calls to reach the steady state (:func:`_reach_steady_state`)."""


def _reach_steady_state(traj: Trajectory) -> int:
    """Describe ``traj`` in mode ``auto`` from a fresh ski-rental state until the rule has switched
    to the compiled short kernels (the window choice's and the fits pass's,
    ``short_pass.ALL_KERNELS``), as a long ``learn``/``classify`` process does; returns the call
    at which it switched (the kernels load from numba's cache, or compile, in that call)."""
    from trajsig.signature.estimation import short_pass, short_path

    short_path.reset()
    for k in range(1, STEADY_MAX_CALLS + 1):
        describe(traj)
        if all(kern.is_compiled for kern in short_pass.ALL_KERNELS):
            return k
    raise RuntimeError(f"the ski-rental rule did not switch within {STEADY_MAX_CALLS} calls")


def _mode_series(label: str) -> tuple[list[str], list[tuple], float, float]:
    """(the 200-sample line, the N-series rows, the per-sample ratio, bytes/sample at 10⁵) of the
    current mode."""
    traj, c = _helix(200)
    describe(traj)  # warm-up: caches
    wall, cpu, k, sig = _time_calls(lambda: describe(traj), budget=5.0)
    ek, et = _errors(sig, c)
    line = (f"{UNIFORM_FIRST}, {label}: **{wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU** "
            f"(median of {k} calls); κ error {ek:.2e}, τ error {et:.2e} (≤ {KAPPA_TOL}, "
            f"{TAU_TOL}: {'met' if ek <= KAPPA_TOL and et <= TAU_TOL else 'MISSED'}). Target ≤ 5 ms.")
    rows, per = [], {}
    for n in (100, 1000, 10_000, 100_000, 1_000_000):
        tr, cn = _scaled_helix(n)
        budget = 3.0 if n <= 10_000 else 0.0
        wall, cpu, k, sig = _time_calls(lambda tr=tr: describe(tr), budget=budget,
                                        min_calls=3 if n <= 10_000 else 1)
        ek, et = _errors(sig, cn)
        per[n] = cpu / n
        rows.append((label, n, wall, cpu, cpu / n * 1e6, n / cpu / 1e6, ek, et, k))
    tr, _ = _scaled_helix(100_000)
    tracemalloc.start()
    describe(tr)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return [line], rows, max(per.values()) / min(per.values()), peak / 1e5


FIRST_CALLS = "first calls (default mode before the ski-rental rule switches: numpy)"
STEADY = "steady state (learn/classify: the rule switched, compiled short kernels)"


def _uniform_section() -> list[str]:
    """The results' uniform-timestamps section: 200 samples warm and cold, the N series 100 … 10⁶
    and its per-sample ratio, memory; each in the two states of a process (:data:`FIRST_CALLS`:
    mode ``numpy``, which ``auto`` runs until the rule switches; :data:`STEADY`: mode ``auto``
    after :func:`_reach_steady_state`)."""
    from trajsig.signature.estimation import short_path

    traj, _ = _helix(200)
    with short_path.using("numpy"):
        first, rows, ratio0, bps0 = _mode_series(FIRST_CALLS)
    with short_path.using("auto"):
        switched = _reach_steady_state(traj)
        steady, rows1, ratio1, bps1 = _mode_series(STEADY)
    anchor = _invariants_py_anchor(traj)
    out = [*first, *steady,
           f"- the steady state: this process's rule switched at 200-sample call {switched} "
           "(bench_describe_speed._reach_steady_state; the kernels loaded from numba's cache).",
           f"- anchor invariants-py 0.3.9 on the same curve: {anchor}."]
    cold = _cold_runs()
    med = [statistics.median(r[k] for r in cold) for k in range(5)]
    out.append(f"- cold (fresh interpreter, the project's bytecode removed, empty numba cache; "
               f"median of {len(cold)}; first calls): "
               f"importing describe {med[0]:.2f} s, first describe() {med[1] * 1e3:.0f} ms, together "
               f"**{med[2]:.2f} s wall** ({med[3]:.2f} s CPU); the second call {med[4] * 1e3:.1f} ms.")
    return [
        *out, "",
        "Scaled helix (1.5 turns, 6 s per 200 samples; σ = 5e-4 × the extent of 200 samples):", "",
        "| state | N | wall (s) | CPU (s) | CPU µs / sample | M samples/s (CPU) | κ err | τ err | values "
        "| calls |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |",
        *[f"| {lab.split(' (')[0]} | {n} | {w:.4f} | {cp:.4f} | {us:.3f} | {ms:.3f} | {a:.2e} | {b:.2e} | "
          f"{'ok' if a <= KAPPA_TOL and b <= TAU_TOL else 'MISSED'} | {k} |"
          for lab, n, w, cp, us, ms, a, b, k in rows + rows1], "",
        f"Per-sample CPU cost, largest / smallest over N = 100 … 10⁶: first calls **{ratio0:.1f}×**, "
        f"steady state **{ratio1:.1f}×** (target ≤ 2×). 10⁶ samples: first calls {rows[-1][2]:.2f} s "
        f"wall, {rows[-1][3]:.2f} s CPU; steady state {rows1[-1][2]:.2f} s wall, {rows1[-1][3]:.2f} s "
        "CPU (target ≤ 1.5 s).", "",
        f"{UNIFORM_LAST} at N = 100000: first calls **{bps0:.0f} bytes/sample**, steady state "
        f"**{bps1:.0f} bytes/sample** (target ≤ 400).",
    ]


def uniform_only() -> None:
    """``--uniform``: re-measure only the uniform section and replace it in the results file."""
    path = Path(__file__).parent / "results" / "describe_speed.md"
    load = os.getloadavg()[0]
    section = _uniform_section()
    lines = path.read_text().split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith(UNIFORM_FIRST))
    end = next(i for i, line in enumerate(lines) if line.startswith(UNIFORM_LAST))
    lines[2] = re.sub(r"Machine load average while measuring: [0-9.]+"
                      r"( \(uniform section, at its start; [0-9.]+ at its end\))*",
                      f"Machine load average while measuring: {load:.1f} (uniform section, at its "
                      f"start; {os.getloadavg()[0]:.1f} at its end)", lines[2])
    atomic_write_text(path, "\n".join(lines[:start] + section + lines[end + 1:]))
    print("\n".join(section))


def main() -> None:
    uniform = _uniform_section()
    trn, cnn = _scaled_helix(200_000, jitter=0.2)
    describe(trn, window=9, degree=6)  # warm: numba's import and the kernels' cached load are not timed
    wall_nu, cpu_nu, _, sig_nu = _time_calls(lambda: describe(trn, window=9, degree=6), budget=0.0,
                                             min_calls=3)
    ek_nu, et_nu = _errors(sig_nu, cnn)
    tru, cnu = _scaled_helix(200_000)  # the same window on uniform times: the errors of the window
    ek_u, et_u = _errors(describe(tru, window=9, degree=6), cnu)
    nu_rows = _nonuniform_rows()
    load_nt = os.getloadavg()[0]
    nt_rows = _nonuniform_target_rows()
    load_se = os.getloadavg()[0]
    se_rows = _se_cost_rows()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# describe() speed: fixed cost per call and scaling (issue 16)", "",
        f"`python bench/bench_describe_speed.py` on {platform.machine()}, Python "
        f"{platform.python_version()}, numpy {np.__version__}, one BLAS thread. Noisy helix, "
        "default describe (automatic window choice); the N series uses a helix that grows with N "
        "at a fixed spacing and noise level (module docstring). Machine "
        f"load average while measuring: {load:.1f} on {os.cpu_count()} cores (shared; absolute "
        "times are inflated accordingly, CPU times less so).", "",
        *uniform, "",
        f"Non-uniform timestamps (±20 % jitter), window 9, degree 6, N = 200000: {wall_nu:.3f} s wall, "
        f"{cpu_nu:.3f} s CPU = **{2e5 / cpu_nu / 1e6:.2f} M samples/s** (target ≥ 1); κ err {ek_nu:.2e}, "
        f"τ err {et_nu:.2e}, against {ek_u:.2e}, {et_u:.2e} with the same window on uniform times "
        "(a 9-sample window is far too short for this noise level: the errors are the window's).", "",
        "Non-uniform timestamps (±20 % jitter), numpy local fits against the compiled per-window "
        "kernels (`local_fit_kernels`; numba loaded beforehand), median CPU of describe() (with "
        "standard errors), the calls alternating; 'diff': the largest difference of κ, τ, κ_s, τ_s, "
        "κ_se, τ_se between the two relative to the channel's largest value:", "",
        "| N | window | numpy (s CPU) | compiled (s CPU) | numpy M/s | compiled M/s | speed-up | diff "
        "| κ, τ err | calls each |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |",
        *nu_rows, "",
        *_se_table(se_rows, load_se),
        *_nonuniform_target_table(nt_rows, load_nt),
    ]
    path = Path(__file__).parent / "results" / "describe_speed.md"
    atomic_write_text(path, "\n".join(lines))
    print("\n".join(lines))


def _parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """One optional section flag; no flag runs everything and rewrites the results file."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--nonuniform", action="store_true",
                   help="print the non-uniform and standard-error rows (no file written)")
    g.add_argument("--se-only", action="store_true", help="replace the standard-error section")
    g.add_argument("--uniform", action="store_true", help="replace the uniform-time section")
    g.add_argument("--nonuniform-target", action="store_true",
                   help="replace (or append) the issue-16 non-uniform target table")
    return p.parse_args(argv)


if __name__ == "__main__":
    args = _parse_args()
    if args.nonuniform:
        print("\n".join(_nonuniform_rows() + _se_cost_rows()))
    elif args.se_only:
        se_only()
    elif args.uniform:
        uniform_only()
    elif args.nonuniform_target:
        load = os.getloadavg()[0]
        table = _nonuniform_target_table(_nonuniform_target_rows(), load)
        results = Path(__file__).parent / "results" / "describe_speed.md"
        if NONUNIFORM_TARGET_HEAD in results.read_text():
            _replace_section(NONUNIFORM_TARGET_HEAD, table)
        else:
            atomic_write_text(results, results.read_text().rstrip("\n") + "\n\n" + "\n".join(table))
            print("\n".join(table))
    else:
        main()
