"""``trajsig view FILE.rrd``: open a recording in the Rerun viewer (or summarise it headless)."""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from trajsig.cli_common import CommandError, check_outputs

HELP = "open a .rrd recording in the Rerun viewer"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "view", help=HELP, description=HELP + " (spawns the `rerun` viewer that rerun-sdk installs).",
        epilog="Without a display: --summary lists what the recording holds; --web serves the web "
        "viewer on 127.0.0.1; --screenshot renders the viewer to a PNG (uses xvfb-run if present).",
    )
    p.add_argument("rrd", metavar="FILE.rrd", help="recording written by `trajsig run` or `trajsig demo`")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--summary", action="store_true",
                      help="print the recording's entities, component types and row counts; no viewer")
    mode.add_argument("--web", action="store_true",
                      help="serve the web viewer on 127.0.0.1 instead of opening a native window")
    mode.add_argument("--screenshot", metavar="OUT.png", help="render the viewer to a PNG and exit")
    p.add_argument("--window-size", default="1600x1000", metavar="WxH",
                   help="viewer window size for --screenshot (default 1600x1000)")
    p.add_argument("--web-port", type=int, default=9090, help="web viewer port for --web (default 9090)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --screenshot file")
    p.set_defaults(func=run)


def rerun_command() -> list[str]:
    """The command that starts the Rerun viewer of this environment."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file() and os.access(here, os.X_OK):
        return [str(here)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def run_viewer(cmd: list[str]) -> int:
    """Run the viewer and wait; Ctrl-C or SIGTERM stop it (with its helper processes) too."""
    posix = hasattr(os, "killpg")
    proc = subprocess.Popen(cmd, start_new_session=posix)

    def stop(sig: int = signal.SIGTERM) -> None:
        if proc.poll() is None:
            if posix:
                os.killpg(proc.pid, sig)
            else:  # pragma: no cover - Windows
                proc.terminate()

    def on_term(signum: int, frame: object) -> None:
        stop()
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        stop(signal.SIGINT)
        return 130
    finally:
        signal.signal(signal.SIGTERM, old)
        stop()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover
            stop(signal.SIGKILL)


def has_display(env: dict[str, str] | None = None) -> bool:
    """True when a native window can be opened (X11/Wayland display set, or macOS/Windows)."""
    env = dict(os.environ) if env is None else env
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def _check_rrd(path: Path) -> None:
    if not path.exists():
        raise CommandError(f"{path}: no such file")
    if path.is_dir():
        raise CommandError(f"{path} is a directory; give the .rrd file (e.g. {path / 'demo.rrd'})")
    with path.open("rb") as f:
        magic = f.read(4)
    if magic not in (b"RRF2", b"RRF1", b"RRF0"):
        raise CommandError(f"{path} is not a Rerun recording (.rrd)")


def print_summary(path: Path) -> None:
    import warnings

    from trajsig.rerun_log import blueprint_count, summarize_rrd

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            summary = summarize_rrd(path)
        except RuntimeError:
            raise CommandError(f"{path}: not a readable Rerun recording (corrupt or truncated)") from None
    if any("truncated" in str(w.message) for w in caught):
        print(f"trajsig view: warning: {path} has no footer; it may be truncated (listing what is readable)",
              file=sys.stderr)
    print(f"{path}: {len(summary)} entities, {blueprint_count(path)} blueprint(s)")
    width = max((len(k) for k in summary), default=10)
    print(f"{'entity':<{width}}  {'rows':>6}  {'static':>6}  archetypes")
    for name, e in summary.items():
        print(f"{name:<{width}}  {e.rows:>6}  {e.static_rows:>6}  {', '.join(sorted(e.archetypes))}")


def run(args: argparse.Namespace) -> int:
    path = Path(args.rrd)
    _check_rrd(path)
    if args.summary:
        print_summary(path)
        return 0
    cmd = rerun_command()
    if args.web:
        cmd += ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(args.web_port),
                "--port", "auto", str(path)]
        print(f"trajsig view: serving the web viewer for {path} at http://127.0.0.1:{args.web_port} "
              "(Ctrl-C stops)", file=sys.stderr)
        return run_viewer(cmd)
    if args.screenshot:
        out = Path(args.screenshot)
        check_outputs([out], [path], force=args.force)
        cmd += [str(path), "--screenshot-to", str(out), "--window-size", args.window_size]
        if not has_display():
            xvfb = shutil.which("xvfb-run")
            if xvfb is None:
                raise CommandError("no display available (DISPLAY/WAYLAND_DISPLAY unset) and xvfb-run "
                                   "is not installed; install xvfb or run on a machine with a display")
            w, _, h = args.window_size.partition("x")
            # screen twice the window so that the pointer (centre of the screen) is off the window
            cmd = [xvfb, "-a", "-s", f"-screen 0 {2 * int(w) + 64}x{2 * int(h) + 64}x24", *cmd]
        rc = subprocess.call(cmd, stdin=subprocess.DEVNULL)
        if rc != 0 or not out.is_file():
            raise CommandError(f"the viewer could not render {out} (exit status {rc})")
        print(f"wrote {out}")
        return 0
    if not has_display():
        raise CommandError(
            f"no display available (DISPLAY/WAYLAND_DISPLAY unset), so the viewer cannot open a window; "
            f"copy {path} to a machine with a display and run `rerun {path.name}` there, or use "
            f"`trajsig view {path} --web` (browser), or `--summary` for a text listing")
    print(f"trajsig view: opening {path} in the Rerun viewer", file=sys.stderr)
    return run_viewer([*cmd, str(path)])
