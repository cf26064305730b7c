"""Start-up (issue 16): `trajsig describe` loads no scipy.interpolate, scipy.ndimage or pywt
(together ~1 s of CPU to import) unless a gap is filled or a smoother runs."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("scipy.interpolate", "scipy.ndimage", "pywt")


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
