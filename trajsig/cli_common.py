"""Shared pieces of the command line: output-path safety, argument parsers, progress bars."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from trajsig.signature.errors import InputError


class CommandError(InputError):
    """A command-level problem reported to the user as one line (exit status 1)."""


def add_force(parser: argparse.ArgumentParser) -> None:
    """Add ``--force`` (allow overwriting existing outputs)."""
    parser.add_argument("--force", action="store_true",
                        help="overwrite existing output files")


def check_outputs(outputs: Iterable[str | os.PathLike[str]],
                  inputs: Iterable[str | os.PathLike[str]] = (), force: bool = False) -> None:
    """Refuse to overwrite an input, or an existing output without ``--force``."""
    ins = {Path(p).resolve() for p in inputs if p is not None}
    for out in outputs:
        if out is None:
            continue
        p = Path(out)
        if p.resolve() in ins:
            raise CommandError(f"output {p} is also an input; refusing to overwrite it")
        if p.exists() and not force:
            raise CommandError(f"output {p} exists; pass --force to overwrite it")
        if p.exists() and p.is_dir():
            raise CommandError(f"output {p} is a directory")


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
