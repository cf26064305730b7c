"""Shared pieces of the command line: output-path safety, argument parsers, progress bars."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TextIO

from trajsig._fileio import check_replaceable
from trajsig.signature.errors import InputError


class CommandError(InputError):
    """A command-level problem reported to the user as one line (exit status 1)."""


def add_force(parser: argparse.ArgumentParser) -> None:
    """Add ``--force`` (allow overwriting existing outputs)."""
    parser.add_argument("--force", action="store_true",
                        help="overwrite existing output files")


def printable(text: str) -> str:
    """``text`` on one line with control characters (terminal escapes) shown as ``\\xNN``."""
    flat = " ".join(text.split())
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in flat)


@contextlib.contextmanager
def recording_errors_as_input_errors() -> Iterator[None]:
    """Turn the Rerun SDK's writer failure (a ``RuntimeError`` such as "File-writer thread shut
    down prematurely" on a full disk) into a one-line :class:`CommandError`."""
    try:
        yield
    except RuntimeError as e:
        text = str(e)
        if "writ" not in text.lower() and "sink" not in text.lower():
            raise
        raise CommandError(f"cannot write the Rerun recording (disk full or not writable?): "
                           f"{printable(text)}") from None


def add_allow_outside(parser: argparse.ArgumentParser) -> None:
    """Add ``--allow-outside-paths`` (manifest rows may name files outside its folder)."""
    parser.add_argument("--allow-outside-paths", action="store_true",
                        help="let manifest rows name files outside the manifest's folder (absolute "
                        "paths, '..'); refused by default, see docs/safety.md")


def spreadsheet_safe(cell: str) -> str:
    """A text cell for a CSV that users open in spreadsheets: a cell that would be read as a
    formula (starting ``=``, ``+``, ``-``, ``@``, tab or carriage return) gets a leading ``'``
    (the OWASP "CSV injection" rule; docs/safety.md). Numbers are not passed through this."""
    return "'" + cell if cell[:1] in ("=", "+", "-", "@", "\t", "\r") else cell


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


def check_source(path: str | os.PathLike[str], option: str) -> None:
    """A camera source (video file, image folder or glob) must exist and be a file or folder: a
    FIFO or device would block or never end."""
    text = os.fspath(path)
    if any(c in text for c in "*?["):
        return
    p = Path(text)
    if not p.exists():
        raise CommandError(f"{option} {text}: no such video file or image folder")
    if not (p.is_file() or p.is_dir()):
        from trajsig._fileio import not_regular_reason

        raise CommandError(f"{option} {text}: {not_regular_reason(p)}, not a video file or image folder")


def check_distinct_sources(left: str | os.PathLike[str], right: str | os.PathLike[str]) -> None:
    """Refuse the same video, folder or image pattern as both the left and the right camera (it
    would "track" or "calibrate" a zero-baseline rig)."""
    check_source(left, "--left")
    check_source(right, "--right")
    same = str(left) == str(right)
    if not same:
        a, b = _identity(Path(left)), _identity(Path(right))
        same = a is not None and a == b
    if same:
        raise CommandError(f"--left and --right name the same source ({left}); give the two cameras' "
                           f"recordings")


def strict_float(text: str) -> float:
    """``float(text)`` without Python's extras a file or option should not have: underscores
    (``1_0`` would be 10) and surrounding junk; ``ValueError`` otherwise. NaN/inf pass (callers
    decide)."""
    s = text.strip()
    if "_" in s or not s:
        raise ValueError(f"not a number: {text!r}")
    return float(s)


def parse_floats(text: str, n: int | None = None, name: str = "value") -> list[float]:
    """Parse ``"a,b,c"`` into finite floats (exactly ``n`` of them when given); no eval."""
    try:
        vals = [strict_float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{name}: expected finite numbers, got {text!r}")
    if n is not None and len(vals) != n:
        raise argparse.ArgumentTypeError(f"{name}: expected {n} comma-separated numbers, got {len(vals)}")
    return vals


def float_list(n: int | None = None, name: str = "value") -> Callable[[str], list[float]]:
    """An argparse ``type=`` for comma-separated floats."""
    def conv(text: str) -> list[float]:
        return parse_floats(text, n, name)
    return conv


MAX_OPTION_VALUE = 1e12
"""Largest magnitude a numeric option accepts (larger values overflow the math; docs/safety.md)."""


def positive_float(text: str) -> float:
    """An argparse ``type=`` for a strictly positive, finite float (at most 1e12)."""
    try:
        v = strict_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not v > 0 or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    if v > MAX_OPTION_VALUE:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_OPTION_VALUE:g}, got {text!r}")
    return v


def positive_or_inf(text: str) -> float:
    """An argparse ``type=`` for a strictly positive float or ``inf`` (no limit)."""
    if text.strip().lower() in ("inf", "infinity"):
        return math.inf
    return positive_float(text)


def finite_float(text: str) -> float:
    """An argparse ``type=`` for a finite float of magnitude at most 1e12 (no ``1_0``)."""
    try:
        v = strict_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    if abs(v) > MAX_OPTION_VALUE:
        raise argparse.ArgumentTypeError(f"expected magnitude <= {MAX_OPTION_VALUE:g}, got {text!r}")
    return v


def strict_int(text: str) -> int:
    """An argparse ``type=`` for an integer of magnitude at most 1e12 (no ``1_0``)."""
    try:
        if "_" in text:
            raise ValueError(text)
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if abs(v) > MAX_OPTION_VALUE:
        raise argparse.ArgumentTypeError(f"expected magnitude <= {MAX_OPTION_VALUE:g}, got {text!r}")
    return v


def unit_float(text: str) -> float:
    """An argparse ``type=`` for a number in [0, 1] (a fraction, a confidence)."""
    try:
        v = strict_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0 <= v <= 1:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
    return v


def _int_at_least(low: int, what: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            if "_" in text:
                raise ValueError(text)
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


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type=`` for an integer ≥ ``low``."""
    return _int_at_least(low, f"≥ {low}")


@contextlib.contextmanager
def warnings_as_lines(command: str) -> Iterator[None]:
    """While the block runs, every warning is printed once per occurrence as the one line
    ``trajsig COMMAND: warning: MESSAGE`` on stderr (no file name, no source line)."""

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        print(f"trajsig {command}: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        yield


def add_cluster_arguments(parser: argparse.ArgumentParser, *, title: str, workers_help: str,
                          shared: str) -> None:
    """``--workers`` / ``--scheduler`` / ``--dashboard`` (Dask; read by :func:`cluster_options`).
    ``shared``: what the remote cluster's workers must see at the same paths."""
    d = parser.add_argument_group(title)
    where = d.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=None, metavar="N", help=workers_help)
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="use the running cluster of this `dask scheduler` (tcp://HOST:PORT); its "
                       f"`dask worker`s must see {shared} at the same paths")
    d.add_argument("--dashboard", default=None, metavar="ADDRESS",
                   help="serve the local cluster's dashboard there, e.g. :8787 (needs bokeh; default off)")


def cluster_options(args: argparse.Namespace, *, local_by_default: bool):
    """The ``trajsig.distributed.ClusterOptions`` of :func:`add_cluster_arguments`' options; None
    (run in this process) when neither ``--workers`` nor ``--scheduler`` is given, unless
    ``local_by_default`` (then a local cluster on every core)."""
    if args.workers is None and args.scheduler is None and not local_by_default:
        if args.dashboard is not None:
            raise CommandError("--dashboard needs --workers (it serves a local cluster's dashboard)")
        return None
    from trajsig.distributed import ClusterOptions

    try:
        return ClusterOptions(workers=args.workers, scheduler=args.scheduler, dashboard=args.dashboard)
    except ValueError as e:
        raise CommandError(str(e)) from None
