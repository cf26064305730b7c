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

# Command name -> (module in trajsig.commands, one-line help), in the order --help lists them.
# Each module defines register(subparsers), which adds its parser and sets ``func`` (a callable
# taking the parsed args, returning int). The table lets ``trajsig --help``/``--version`` and
# every command import only the module they run (importing all of them pulls in scipy, numba, cv2:
# seconds). tests/cli/test_cli_lazy.py checks this table against the modules' own parsers.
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


BLAS_THREADS_ENV: dict[str, str] = {"OPENBLAS_NUM_THREADS": "1"}
"""Set (unless the user set them) before a command imports numpy: one BLAS thread. The arrays
of a command are small matrices or many thin products, where OpenBLAS's second thread spins
rather than helps; measured on the 2-core machine (docs/performance.md, Start-up): a repeat
``describe()`` of the demo trajectory 2.2x less CPU, ``describe()`` of 10⁶ samples 1.5x less CPU
and less wall. ``trajsig classify`` runs its own threads, and the Dask workers of ``trajsig
batch`` get the same setting (:data:`trajsig.distributed.WORKER_ENV`)."""


def _one_blas_thread() -> None:
    for name, value in BLAS_THREADS_ENV.items():
        os.environ.setdefault(name, value)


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
    for p in sub.choices.values():
        if p.get_default("func") is not None:
            _strict_numbers(p)
    return parser


def _strict_numbers(parser: argparse.ArgumentParser) -> None:
    """Every plain ``type=float`` / ``type=int`` option gets the strict parsers of
    :mod:`trajsig.cli_common`: no NaN/inf, no ``1_0`` (Python reads it as 10), magnitude at most
    1e12 (larger values overflow the math), so a bad value is a usage error naming the option."""
    from trajsig.cli_common import finite_float, strict_int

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


_HANDLER_PID: list[int] = []
OWN_SIGNALS = frozenset({"batch"})
"""Commands that manage worker processes (dask), their signals and their own resumable output
folder themselves: no SIGTERM handler, and their state files may be rewritten (batch's own
checks protect user files; trajsig/batch/)."""


def _on_sigterm(signum: int, frame: object) -> None:
    if _HANDLER_PID and os.getpid() != _HANDLER_PID[-1]:  # a forked child: the default action
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    raise Terminated()


@contextlib.contextmanager
def _sigterm_cleans_up(command: str | None = None) -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` for the duration (main thread only, and only where
    nothing else handles SIGTERM)."""
    if (threading.current_thread() is not threading.main_thread() or command in OWN_SIGNALS
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return
    _HANDLER_PID.append(os.getpid())
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        _HANDLER_PID.pop()


def _message(e: BaseException) -> str:
    if isinstance(e, MemoryError):
        return "not enough memory for this input (see docs/safety.md for the size limits)"
    if isinstance(e, RecursionError):
        return "input nested too deeply"
    if isinstance(e, OverflowError | FloatingPointError):
        return f"numeric overflow: {e}; input values are too large"
    from trajsig.cli_common import printable

    return printable(str(e)) or type(e).__name__


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    _one_blas_thread()
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    from trajsig.progress import set_command

    set_command(f"trajsig {args.command}")
    try:
        # One output rule for every command (trajsig._fileio): without --force, creation is
        # exclusive; with it, only regular files are replaced.
        replace = bool(getattr(args, "force", False)) or args.command in OWN_SIGNALS
        with _sigterm_cleans_up(args.command), output_policy(replace_existing=replace):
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
