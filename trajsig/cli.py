"""The ``trajsig`` command line: one sub-command per module in :mod:`trajsig.commands`.

Bad input ends in a one-line ``trajsig CMD: error: ...`` on stderr and exit status 1 (usage
errors: 2); no traceback unless ``TRAJSIG_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
import zipfile
from collections.abc import Iterator, Sequence
from typing import NoReturn

from trajsig import __version__
from trajsig._fileio import output_policy
from trajsig.cli_common import finite_float, printable, strict_int

# Sub-command modules, in the order --help lists them. Each defines register(subparsers),
# which adds its parser and sets ``func`` (a callable taking the parsed args, returning int).
COMMAND_MODULES: tuple[str, ...] = (
    "calibrate",
    "track",
    "smooth",
    "describe",
    "reproduce",
    "compare",
    "run",
    "demo",
    "view",
    "import_data",
    "learn",
    "generate",
    "classify",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line: ``PROG: error: MSG (see PROG --help)``."""

    def error(self, message: str) -> NoReturn:
        msg = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {msg} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="trajsig",
        description="Stereo hand-trajectory capture, generalized signatures (Wu & Li 2010), "
        "invariant reproduction and DTW matching.",
    )
    parser.add_argument("--version", action="version", version=f"trajsig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"trajsig.commands.{name}").register(sub)
    for p in sub.choices.values():
        _strict_numbers(p)
    return parser


def _strict_numbers(parser: argparse.ArgumentParser) -> None:
    """Every plain ``type=float`` / ``type=int`` option gets the strict parsers of
    :mod:`trajsig.cli_common`: no NaN/inf, no ``1_0`` (Python reads it as 10), magnitude at most
    1e12 (larger values overflow the math), so a bad value is a usage error naming the option."""
    for action in parser._actions:
        if action.type is float:
            action.type = finite_float
        elif action.type is int:
            action.type = strict_int


def _error_types() -> tuple[type[BaseException], ...]:
    types: list[type[BaseException]] = [ValueError, OSError, ArithmeticError, zipfile.BadZipFile, EOFError]
    try:
        import cv2

        types.append(cv2.error)
    except ImportError:  # pragma: no cover - cv2 is a hard dependency
        pass
    return tuple(types)


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM so that ``finally`` blocks clean up as on Ctrl-C."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated()


@contextlib.contextmanager
def _sigterm_cleans_up() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` for the duration (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _message(e: BaseException) -> str:
    if isinstance(e, MemoryError):
        return "not enough memory for this input (see docs/safety.md for the size limits)"
    if isinstance(e, RecursionError):
        return "input nested too deeply"
    if isinstance(e, OverflowError | FloatingPointError):
        return f"numeric overflow: {e}; input values are too large"
    return printable(str(e)) or type(e).__name__


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        # One output rule for every command (trajsig._fileio): without --force, creation is
        # exclusive; with it, only regular files are replaced.
        with _sigterm_cleans_up(), output_policy(replace_existing=bool(getattr(args, "force", False))):
            return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        return 0
    except KeyboardInterrupt:
        print(f"trajsig {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"trajsig {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except (*_error_types(), MemoryError, RecursionError) as e:
        if os.environ.get("TRAJSIG_DEBUG"):
            raise
        print(f"trajsig {args.command}: error: {_message(e)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
