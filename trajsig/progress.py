"""One progress display for every command.

On a terminal, a tqdm bar on stderr that disappears when done. When stderr is not a terminal
(a log file, a pipe, CI), no carriage returns and no bar: a plain status line
``trajsig CMD: DESC 40/150 UNIT (27 %), 12 s`` at most every ``interval`` seconds (default 10 s),
so a long step is never silent in a log and a short one writes nothing.

Use :func:`progress` as a context manager (``bar.update(n)``, ``bar.write(msg)``) or
:func:`track` to wrap an iterable.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, TYPE_CHECKING, TypeVar

T = TypeVar("T")

DEFAULT_INTERVAL_S = 10.0
_command = "trajsig"

if TYPE_CHECKING:
    from tqdm import tqdm


def set_command(name: str) -> None:
    """Name the running command (``trajsig track``) for the status lines; set by the CLI."""
    global _command
    _command = name


def is_terminal(stream: IO[str] | None = None) -> bool:
    """True when ``stream`` (default stderr) is an interactive terminal."""
    s = sys.stderr if stream is None else stream
    try:
        return bool(s.isatty())
    except (AttributeError, ValueError):
        return False


class Progress:
    """Progress of one step of ``total`` items (None: unknown) for command ``prog`` (default:
    the one named by :func:`set_command`).

    ``enabled=False`` shows nothing (``--quiet``/``--no-progress``). ``bar`` forces the tqdm
    bar on or off (default: on a terminal). ``interval``: seconds between plain status lines
    (env ``TRAJSIG_PROGRESS_INTERVAL`` overrides the default).
    """

    def __init__(self, total: int | None, desc: str, unit: str = "item", *, prog: str | None = None,
                 enabled: bool = True, bar: bool | None = None, stream: IO[str] | None = None,
                 interval: float | None = None) -> None:
        self.total = None if total is None or total <= 0 else int(total)
        self.desc, self.unit, self.prog = desc, unit, _command if prog is None else prog
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        if interval is None:
            interval = float(os.environ.get("TRAJSIG_PROGRESS_INTERVAL", DEFAULT_INTERVAL_S))
        self.interval = interval
        self.n = 0
        self._t0 = time.monotonic()
        self._last = self._t0
        self._bar: tqdm | None = None
        if enabled and (is_terminal(self.stream) if bar is None else bar):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream, leave=False,
                             dynamic_ncols=True)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def status_line(self) -> str:
        """The plain status line for the current count."""
        done = f"{self.n}/{self.total}" if self.total else f"{self.n}"
        pct = f" ({100.0 * self.n / self.total:.0f} %)" if self.total else ""
        return f"{self.prog}: {self.desc} {done} {self.unit}{pct}, {time.monotonic() - self._t0:.0f} s"

    def update(self, n: int = 1) -> None:
        """Count ``n`` more items done."""
        self.n += n
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(n)
            return
        now = time.monotonic()
        if now - self._last >= self.interval:
            self._last = now
            print(self.status_line(), file=self.stream, flush=True)

    def write(self, message: str) -> None:
        """Print a message (a warning) without breaking the bar."""
        if self._bar is not None:
            self._bar.write(message, file=self.stream)
        else:
            print(message, file=self.stream, flush=True)

    def close(self) -> None:
        """Remove the bar (nothing is printed for a plain stream)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def track(items: Iterable[T], desc: str, unit: str = "item", *, total: int | None = None,
          prog: str | None = None, enabled: bool = True, **kw: object) -> Iterator[T]:
    """Iterate ``items`` while showing :class:`Progress` (total from ``len(items)`` if known)."""
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = None
    with Progress(total, desc, unit, prog=prog, enabled=enabled, **kw) as p:
        for item in items:
            yield item
            p.update(1)
