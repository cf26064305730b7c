"""The ``trajsig`` command line: one sub-command per module in :mod:`trajsig.commands`.

Bad input ends in a one-line ``trajsig CMD: error: ...`` on stderr and exit status 1 (usage
errors: 2); no traceback unless ``TRAJSIG_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from trajsig import __version__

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
    "batch",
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
    return parser


def _error_types() -> tuple[type[BaseException], ...]:
    types: list[type[BaseException]] = [ValueError, OSError]
    try:
        import cv2

        types.append(cv2.error)
    except ImportError:  # pragma: no cover - cv2 is a hard dependency
        pass
    return tuple(types)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        return 0
    except KeyboardInterrupt:
        print(f"trajsig {args.command}: interrupted", file=sys.stderr)
        return 130
    except _error_types() as e:
        if os.environ.get("TRAJSIG_DEBUG"):
            raise
        msg = " ".join(str(e).split()) or type(e).__name__
        print(f"trajsig {args.command}: error: {msg}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
