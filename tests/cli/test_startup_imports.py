"""Start-up (issue 16): `trajsig describe` loads no scipy.interpolate, scipy.ndimage or pywt
(together ~1 s of CPU to import) unless a gap is filled or a smoother runs, nor the reproduction
assessor, pyarrow (small CSVs are read without it) or OpenSSL's hashlib."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

HEAVY = ("scipy.interpolate", "scipy.ndimage", "pywt", "trajsig.reproduce.assess", "pyarrow", "hashlib")


def test_describe_command_imports_stay_light() -> None:
    code = ("import sys; import trajsig.commands.describe; "
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules) or 'none')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "none"


def test_gap_filling_still_imports_pchip() -> None:
    """The lazy import is real: filling a gap works and loads scipy.interpolate then."""
    code = ("import sys, numpy as np; from trajsig.signature.gaps import fill_short_gaps; "
            "from trajsig.signature.trajectory import Trajectory; "
            "x = np.column_stack([np.arange(10.0)] * 3); x[4] = np.nan; "
            "f = fill_short_gaps(Trajectory(np.arange(10.0), x), 3); "
            "print(float(f.xyz[4, 0]), 'scipy.interpolate' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["4.0", "True"]


def _blas_threads_after_describe(tmp_path, env: dict[str, str]) -> list[int]:
    """[exit status, the thread count of each OpenBLAS loaded] after an in-process describe."""
    import os

    traj = tmp_path / "traj.csv"
    out_path = tmp_path / f"sig{len(list(tmp_path.iterdir()))}.npz"
    traj.write_text("t,x,y,z\n" + "".join(f"{i / 25},{np.cos(i / 9)},{np.sin(i / 9)},{i / 60}\n"
                                          for i in range(60)))
    code = ("import sys; from trajsig.cli import main; "
            f"rc = main(['describe', {str(traj)!r}, '-o', {str(out_path)!r}]); "
            "from threadpoolctl import threadpool_info; "
            "print(rc, *[p['num_threads'] for p in threadpool_info() if p['internal_api'] == 'openblas'])")
    run_env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"} | env
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=run_env)
    return [int(v) for v in out.stdout.split()]


def test_commands_run_one_blas_thread_unless_the_user_says(tmp_path) -> None:
    """trajsig/cli.py sets OPENBLAS_NUM_THREADS=1 before numpy is imported (the second thread
    spins on small products: docs/performance.md); a user's own setting is kept."""
    assert _blas_threads_after_describe(tmp_path, {}) == [0, 1]
    assert _blas_threads_after_describe(tmp_path, {"OPENBLAS_NUM_THREADS": "2"}) == [0, 2]
