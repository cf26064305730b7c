"""Input limits and input-file checks shared by every reader (docs/safety.md).

Sizes are checked *before* anything is allocated: a request that cannot fit (an NPZ header
declaring 10¹² samples, ``--n-points 100000000``, ``--resample-step 1e-7`` on a long path) is
refused with a one-line :class:`~trajsig.signature.errors.InputError` naming the limit and how
to raise it. Values are checked against a magnitude limit, beyond which the estimators' powers of
coordinates and derivatives (speed³, products of third derivatives) overflow float64.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from trajsig.signature.errors import FileFormatError, InputError

MAX_SAMPLES_DEFAULT = 10_000_000
"""Default most samples in one trajectory or signature (environment ``TRAJSIG_MAX_SAMPLES``)."""
MAX_BYTES_DEFAULT = 2 * 1024**3
"""Default most bytes of one array read from a file (environment ``TRAJSIG_MAX_BYTES``)."""
MAX_ABS_VALUE = 1e15
"""Largest magnitude of a time, coordinate or signature value in a file (rescale beyond it)."""


def _env_limit(name: str, default: int) -> int:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        v = int(text)
    except ValueError:
        raise InputError(f"environment variable {name}={text!r} is not an integer") from None
    if v < 1:
        raise InputError(f"environment variable {name}={text!r} must be positive")
    return v


def max_samples() -> int:
    """The sample limit: ``TRAJSIG_MAX_SAMPLES`` or :data:`MAX_SAMPLES_DEFAULT`."""
    return _env_limit("TRAJSIG_MAX_SAMPLES", MAX_SAMPLES_DEFAULT)


def max_bytes() -> int:
    """The per-array byte limit: ``TRAJSIG_MAX_BYTES`` or :data:`MAX_BYTES_DEFAULT`."""
    return _env_limit("TRAJSIG_MAX_BYTES", MAX_BYTES_DEFAULT)


def check_samples(n: float, what: str) -> None:
    """Refuse ``n`` samples (a float is fine: ``length / step`` before rounding) beyond the limit."""
    lim = max_samples()
    if not n <= lim:  # also NaN
        raise InputError(f"{what}: {n:.4g} samples exceed the limit of {lim} (set TRAJSIG_MAX_SAMPLES "
                         f"to raise it; see docs/safety.md)")


def check_bytes(n: float, what: str) -> None:
    """Refuse an allocation of ``n`` bytes beyond the per-array limit."""
    lim = max_bytes()
    if not n <= lim:
        raise InputError(f"{what}: {n:.4g} bytes exceed the limit of {lim} (set TRAJSIG_MAX_BYTES to "
                         f"raise it; see docs/safety.md)")


def regular_file(path: str | os.PathLike[str], what: str = "file") -> Path:
    """``path`` if it is an existing regular file (symlinks followed), else :class:`FileFormatError`:
    a FIFO would block forever, ``/dev/zero`` never ends, a folder is no file."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FileFormatError(f"{p}: no such {what}") from None
    except NotADirectoryError:
        raise FileFormatError(f"{p}: no such {what} (a parent is not a folder)") from None
    except OSError as e:
        raise FileFormatError(f"{p}: cannot read {what}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket"
                if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise FileFormatError(f"{p}: is {kind}, not a regular {what}")
    return p
