"""``trajsig view FILE.rrd``: open a recording in the Rerun viewer (or summarise it headless)."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

from trajsig.cli_common import CommandError, check_outputs, strict_int

HELP = "open a .rrd recording in the Rerun viewer"


SCREENSHOT_HELP = (
    "render the viewer to a PNG of exactly --window-size pixels and exit. The viewer runs headless "
    "(no display, no xvfb needed) but needs a Vulkan driver; on a machine without a GPU install the "
    "software one (Debian/Ubuntu: apt-get install mesa-vulkan-drivers). The time cursor is put on "
    "the last frame"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "view", help=HELP, description=HELP + " (spawns the `rerun` viewer that rerun-sdk installs; "
        "recordings open in rerun 0.46). The viewer's own log lines (INFO/WARN, analytics notice) "
        "are kept out of the terminal; a failing viewer is reported in one line.",
        epilog="Without a display: --summary lists what the recording holds; --web serves the web "
        "viewer on 127.0.0.1; --screenshot renders the viewer to a PNG (headless; needs a Vulkan "
        "driver, e.g. Debian's mesa-vulkan-drivers).",
    )
    p.add_argument("rrd", metavar="FILE.rrd", help="recording written by `trajsig run` or `trajsig demo`")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--summary", action="store_true",
                      help="print the recording's entities, component types and row counts; no viewer")
    mode.add_argument("--web", action="store_true",
                      help="serve the web viewer on 127.0.0.1 instead of opening a native window")
    mode.add_argument("--screenshot", metavar="OUT.png", help=SCREENSHOT_HELP)
    p.add_argument("--window-size", default="1600x1000", metavar="WxH", type=window_size,
                   help="size of the --screenshot image in pixels (default 1600x1000)")
    p.add_argument("--web-port", type=web_port, default=9090, metavar="PORT",
                   help="web viewer port on 127.0.0.1 for --web (default 9090; 0: a free one, announced)")
    p.add_argument("--timeout", type=float, default=180.0, metavar="S",
                   help="--screenshot: give up after S seconds (default 180; software rendering is slow)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --screenshot file")
    p.set_defaults(func=run)


def window_size(text: str) -> tuple[int, int]:
    """An argparse ``type=`` for ``WxH`` (pixels, each 200..8192)."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    if not sep or size is None or not all(200 <= v <= 8192 for v in size):
        raise argparse.ArgumentTypeError(f"expected WxH in pixels, each 200..8192, got {text!r}")
    return size


def web_port(text: str) -> int:
    """An argparse ``type=`` for a TCP port: 0 (a free one) to 65535."""
    try:
        port = strict_int(text)
    except argparse.ArgumentTypeError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port 0..65535 (0: a free one), got {text!r}")
    return port


def claim_web_port(port: int, host: str = "127.0.0.1") -> int:
    """The port the web viewer will serve on: ``port`` checked free on ``host`` (bound and
    released), or, for 0, a free one chosen now. Raises :class:`CommandError` naming the port
    when something already listens there, before anything is announced or started."""
    if port == 0:
        return free_port()
    with socket.socket() as s:
        try:
            s.bind((host, port))
        except OSError as e:
            why = "in use" if e.errno == errno.EADDRINUSE else (e.strerror or str(e)).lower()
            raise CommandError(f"port {port} on {host} is {why}; choose another with --web-port "
                               "(0 picks a free one)") from None
    return port


def rerun_command() -> list[str]:
    """The command that starts the Rerun viewer of this environment."""
    here = Path(sys.executable).parent / "rerun"
    if here.is_file() and os.access(here, os.X_OK):
        return [str(here)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def viewer_env() -> dict[str, str]:
    """Environment for the viewer: its INFO/WARN log lines off unless RUST_LOG asks for them."""
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "error")
    return env


VULKAN_PACKAGE = "mesa-vulkan-drivers"
MISSING_VULKAN = (f"no usable Vulkan driver for the viewer to render with; on a machine without a GPU "
                  f"install the software one (Debian/Ubuntu: apt-get install {VULKAN_PACKAGE})")


def diagnose(log: str) -> str | None:
    """A one-line explanation of a viewer failure from its log, naming what to install, or None."""
    low = log.lower()
    if any(k in low for k in ("no graphics adapter", "r32float", "no suitable adapter",
                              "failed to get render context", "failed to create wgpu")):
        return MISSING_VULKAN
    if "failed to open display" in low or "xopendisplay" in low or "neither wayland_display" in low:
        return ("the viewer cannot open a window on this display; use --screenshot (headless), "
                "--web or --summary")
    return None


def _log_tail(log: str) -> str:
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    keep = [ln for ln in lines if any(k in ln for k in ("ERROR", "error", "panicked", "Error"))]
    return (keep or lines or ["no output"])[-1][:300]


def run_viewer(cmd: list[str]) -> int:
    """Run the viewer and wait; Ctrl-C or SIGTERM stop it (with its helper processes) too.

    The viewer's output goes to a temporary log, not to the terminal; a non-zero exit raises
    :class:`CommandError` with a one-line diagnosis.
    """
    posix = hasattr(os, "killpg")
    with tempfile.TemporaryFile(mode="w+", encoding="utf-8", errors="replace") as log:
        proc = subprocess.Popen(cmd, start_new_session=posix, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=viewer_env())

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
            rc = proc.wait()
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
        if rc not in (0, -signal.SIGTERM, -signal.SIGINT):
            log.seek(0)
            text = log.read()
            raise CommandError(f"the viewer exited with status {rc}: {diagnose(text) or _log_tail(text)}")
        return 0


def vulkan_driver_present(env: Mapping[str, str] | None = None) -> bool:
    """True unless this is Linux and no Vulkan driver manifest (ICD) is installed."""
    if not sys.platform.startswith("linux"):
        return True
    env = os.environ if env is None else env
    if env.get("VK_ICD_FILENAMES") or env.get("VK_DRIVER_FILES"):
        return True
    dirs = [Path(d) / "vulkan" / "icd.d" for d in
            [*env.get("XDG_DATA_DIRS", "/usr/local/share:/usr/share").split(":"), "/etc"] if d]
    return any(d.is_dir() and any(d.glob("*.json")) for d in dirs)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def take_screenshot(rrd: Path, out: Path, size: tuple[int, int], timeout: float = 180.0) -> tuple[int, int]:
    """Render ``rrd`` in a headless viewer of ``size`` (W, H) pixels, time cursor on the last
    camera frame (paused), into the PNG ``out`` (written atomically). Returns the image size
    written."""
    import cv2
    import numpy as np
    import rerun as rr

    from trajsig.signature.atomic import atomic_path

    if not vulkan_driver_present():
        raise CommandError(MISSING_VULKAN)
    from trajsig.rerun_log import last_frame

    # the last camera frame: everything tracked is drawn, and the images are still there
    frame = last_frame(rrd, "world/cam_left/image")
    if frame is None:
        frame = last_frame(rrd)
    port = free_port()
    cmd = [*rerun_command(), "--headless", "--hide-welcome-screen", "--port", str(port),
           "--window-size", f"{size[0]}x{size[1]}"]
    deadline = time.monotonic() + timeout
    with tempfile.TemporaryDirectory(prefix="trajsig-view-") as tmp:
        shot = Path(tmp) / "shot.png"
        log_path = Path(tmp) / "viewer.log"
        with log_path.open("w", encoding="utf-8", errors="replace") as log:
            proc = subprocess.Popen(cmd, start_new_session=hasattr(os, "killpg"), stdin=subprocess.DEVNULL,
                                    stdout=log, stderr=subprocess.STDOUT,
                                    env={**viewer_env(), "RERUN_APP_ONLY": "true"})
        try:
            viewer = None
            while viewer is None:
                if proc.poll() is not None:
                    text = log_path.read_text(encoding="utf-8", errors="replace")
                    raise CommandError(f"the viewer exited with status {proc.returncode}: "
                                       f"{diagnose(text) or _log_tail(text)}")
                try:
                    viewer = rr.Viewer.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                    viewer.get_state()
                except Exception:  # not listening yet
                    viewer = None
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.5)
            viewer.open(str(rrd.resolve()))
            if frame is None:
                viewer.set_time("frame", play_state="following")
            else:
                viewer.set_time("frame", sequence=int(frame), play_state="paused")
            # The first screenshot makes the viewer decode and upload the images at that time;
            # the second, a moment later, has them. Software rendering can miss the viewer's 15 s
            # answer deadline: retry until --timeout.
            shots = 0
            while shots < 2:
                try:
                    viewer.save_screenshot(str(shot))
                    shots += 1
                    time.sleep(1.0)
                except (TimeoutError, RuntimeError):
                    if time.monotonic() > deadline or proc.poll() is not None:
                        raise
        except CommandError:
            raise
        except Exception as e:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=3)  # a crashing viewer: let it finish its log
            text = log_path.read_text(encoding="utf-8", errors="replace")
            why = diagnose(text) or f"{type(e).__name__}: {' '.join(str(e).split())}"
            raise CommandError(f"the viewer could not render {rrd}: {why}") from None
        finally:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM) if hasattr(os, "killpg") else proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover
                os.killpg(proc.pid, signal.SIGKILL)
        img = cv2.imread(str(shot), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise CommandError(f"the viewer wrote no readable image for {rrd}")
        if (img.shape[1], img.shape[0]) != size:  # a high-DPI render: back to the pixels asked for
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        with atomic_path(out, suffix=".png") as tmp_out:
            if not cv2.imwrite(str(tmp_out), np.ascontiguousarray(img)):
                raise CommandError(f"cannot write {out}")
        return int(img.shape[1]), int(img.shape[0])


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
        port = claim_web_port(args.web_port)
        cmd += ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port),
                "--port", "auto", str(path)]
        print(f"trajsig view: serving the web viewer for {path} at http://127.0.0.1:{port} "
              "(Ctrl-C stops)", file=sys.stderr)
        return run_viewer(cmd)
    if args.screenshot:
        out = Path(args.screenshot)
        check_outputs([out], [path], force=args.force)
        w, h = take_screenshot(path, out, args.window_size, timeout=args.timeout)
        print(f"wrote {out} ({w}x{h})")
        return 0
    if not has_display():
        raise CommandError(
            f"no display available (DISPLAY/WAYLAND_DISPLAY unset), so the viewer cannot open a window; "
            f"copy {path} to a machine with a display and run `rerun {path.name}` there, or use "
            f"`trajsig view {path} --web` (browser), or `--summary` for a text listing")
    print(f"trajsig view: opening {path} in the Rerun viewer", file=sys.stderr)
    return run_viewer([*cmd, str(path)])
