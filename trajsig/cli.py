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

# Command name -> (module in trajsig.commands, one-line help), in the order --help lists them.
# Each module defines register(subparsers), which adds its parser and sets ``func`` (a callable
# taking the parsed args, returning int). The table lets ``trajsig --help``/``--version`` and
# every command import only the module they run (importing all of them pulls in scipy, numba, cv2:
# seconds). tests/test_cli_lazy.py checks this table against the modules' own parsers.
COMMANDS: dict[str, tuple[str, str]] = {
    "calibrate": ("calibrate", "calibrate a stereo pair from checkerboard images or videos (writes the "
                  "rig YAML/JSON)"),
    "rig": ("rig", "build a rig file from given intrinsics, distortion, R and T (plain text, OpenCV YAML, "
            "JSON)"),
    "track": ("track", "track the hand in a stereo pair of streams (CamShift) and triangulate a 3-D "
              "trajectory"),
    "smooth": ("smooth", "smooth a trajectory (adaptive moving average and/or wavelet smoother, paper "
               "Sec. 6.1)"),
    "describe": ("describe", "compute the generalized signature [kappa, kappa_s, tau, tau_s] (+ speed) "
                 "of a trajectory"),
    "reproduce": ("reproduce", "reproduce a trajectory from a signature (with invariant variants)"),
    "compare": ("compare", "compare two signatures or two trajectories (DTW, ū = 2u/(P+Q), "
                "rigid-alignment errors)"),
    "run": ("run", "track, smooth, describe, reproduce and compare a stereo recording (with a Rerun "
            "recording)"),
    "demo": ("demo", "render a synthetic stereo rig and signing hand, calibrate, run the pipeline "
             "(writes demo.rrd)"),
    "view": ("view", "open a .rrd recording in the Rerun viewer"),
    "import": ("import_data", "import Auslan PowerGlove or MSR Action3D recordings as trajectory CSVs "
               "plus a manifest"),
    "learn": ("learn", "learn GMM class models (+ DTW templates) from a manifest of labelled "
              "trajectories"),
    "generate": ("generate", "generate a signature or trajectory of a motion class by GMR (optionally "
                 "sampled variants)"),
    "classify": ("classify", "classify trajectories by signature DTW nearest neighbour or class-model "
                 "likelihood"),
    "batch": ("batch", "run the whole chain on every recording of a manifest, in parallel on Dask (one "
              "machine or a cluster)"),
}
COMMAND_MODULES: tuple[str, ...] = tuple(module for module, _ in COMMANDS.values())


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line: ``PROG: error: MSG (see PROG --help)``."""

    def error(self, message: str) -> NoReturn:
        msg = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {msg} (see '{self.prog} --help')\n")


def _command_in(argv: Sequence[str]) -> str | None:
    """The sub-command named in ``argv``: its first argument that is not an option (the top-level
    parser has only -h/--help and --version, which take no value)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``argv``, only the sub-command it names is imported and fully registered
    (the others get a help-only stub); without, every sub-command is."""
    parser = _Parser(
        prog="trajsig",
        description="Stereo hand-trajectory capture, generalized signatures (Wu & Li 2010), "
        "invariant reproduction and DTW matching.",
    )
    parser.add_argument("--version", action="version", version=f"trajsig {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    wanted = None if argv is None else _command_in(argv)
    for name, (module, help_text) in COMMANDS.items():
        if argv is None or name == wanted:
            importlib.import_module(f"trajsig.commands.{module}").register(sub)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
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
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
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
