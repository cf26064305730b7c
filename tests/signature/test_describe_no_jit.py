"""describe() runs on numpy alone: no JIT compiler is imported (a cold call has nothing to
compile; numba's import alone took about 0.8 s)."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import sys
import numpy as np
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.trajectory import Trajectory
c = curves.helix(n=120)
rng = np.random.default_rng(0)
describe(Trajectory(c.t, c.xyz + rng.normal(0, 1e-3, c.xyz.shape)))
t = c.t + rng.uniform(-0.2, 0.2, c.t.size) * (c.t[1] - c.t[0])
describe(Trajectory(t, c.xyz), window=9, degree=6)
describe(Trajectory(c.t, c.xyz), estimator="joint")
print(sorted(m for m in sys.modules if m == "numba" or m.startswith("numba.") or m == "llvmlite"))
"""


def test_describe_imports_no_numba() -> None:
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
