"""Atomic file output: the project's one writer lives in :mod:`trajsig._fileio` (a base-layer
module every layer may import); this module re-exports it for the ``signature`` layer's users.
"""

from __future__ import annotations

from trajsig._fileio import (
    OutputError,
    OutputWriteError,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_replaceable,
    current_umask,
    file_mode,
    output_policy,
)

__all__ = ["OutputError", "OutputWriteError", "atomic_path", "atomic_write_bytes", "atomic_write_text",
           "check_replaceable", "current_umask", "file_mode", "output_policy"]
