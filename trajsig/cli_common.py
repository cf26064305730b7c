"""Shared pieces of the command line: output-path safety, argument parsers, progress bars."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from trajsig._fileio import check_replaceable
from trajsig.signature.errors import InputError


class CommandError(InputError):
    """A command-level problem reported to the user as one line (exit status 1)."""


def add_force(parser: argparse.ArgumentParser) -> None:
    """Add ``--force`` (allow overwriting existing outputs)."""
    parser.add_argument("--force", action="store_true",
                        help="overwrite existing output files")


def _identity(p: Path) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of an existing file (symlinks followed), else None."""
    try:
        st = os.stat(p)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def check_outputs(outputs: Iterable[str | os.PathLike[str] | None],
                  inputs: Iterable[str | os.PathLike[str] | None] = (), force: bool = False) -> None:
    """Check the complete set of one command's outputs before anything is computed or written.

    Refused, each with a one-line :class:`CommandError` / :class:`~trajsig._fileio.OutputError`:
    an output that is also an input (same path after resolving ``..`` and symlinks, or the same
    file through a hard link); two outputs naming the same file (e.g. ``calibrate`` ``-o`` and a
    derived ``--camera-info`` file); an output that is not a regular file (directory, symlink,
    device, FIFO: never replaced, even with ``--force``); an existing output without ``--force``;
    an output written as a folder (``out/``). The writers enforce the same rules again at the
    final rename (:mod:`trajsig._fileio`), so a file that appears meanwhile is not replaced.
    """
    ins: dict[Path, str] = {}
    in_ids: dict[tuple[int, int], str] = {}
    for p in inputs:
        if p is None:
            continue
        q = Path(p)
        ins[q.resolve()] = str(p)
        ident = _identity(q)
        if ident is not None and q.is_file():
            in_ids[ident] = str(p)
    seen: dict[Path, str] = {}
    for out in outputs:
        if out is None:
            continue
        p = Path(out)
        r = p.resolve()
        if r in ins or (_identity(p) is not None and _identity(p) in in_ids):
            src = ins.get(r) or in_ids[_identity(p)]  # type: ignore[index]
            raise CommandError(f"output {out} is also an input ({src}); refusing to overwrite it")
        if r in seen:
            raise CommandError(f"outputs {seen[r]} and {out} are the same file; give different names")
        seen[r] = str(out)
        check_replaceable(out, replace=force)


def parse_floats(text: str, n: int | None = None, name: str = "value") -> list[float]:
    """Parse ``"a,b,c"`` into floats (exactly ``n`` of them when given); no eval."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(vals) != n:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} comma-separated numbers, got {len(vals)}")
    return vals


def float_list(n: int | None = None, name: str = "value") -> Callable[[str], list[float]]:
    """An argparse ``type=`` for comma-separated floats."""
    def conv(text: str) -> list[float]:
        return parse_floats(text, n, name)
    return conv


def positive_float(text: str) -> float:
    """An argparse ``type=`` for a strictly positive float."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def first_existing(paths: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Paths among ``paths`` that exist (for messages)."""
    return [Path(p) for p in paths if Path(p).exists()]


def _int_at_least(low: int, what: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        return v
    return conv


non_negative_int = _int_at_least(0, "non-negative")
"""An argparse ``type=`` for an integer ≥ 0."""
positive_int = _int_at_least(1, "positive")
"""An argparse ``type=`` for an integer ≥ 1."""
