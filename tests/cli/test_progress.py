"""The one progress helper: a bar on a terminal, plain timed status lines (no carriage returns)
elsewhere, nothing when disabled."""

from __future__ import annotations

import io

import pytest

from trajsig import progress as pg


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_stream_gets_timed_status_lines_without_cr(monkeypatch: pytest.MonkeyPatch) -> None:
    now = [0.0]
    monkeypatch.setattr(pg.time, "monotonic", lambda: now[0])
    out = io.StringIO()
    p = pg.Progress(150, "tracking", "pairs", prog="trajsig track", stream=out, interval=10.0)  # t=0
    for t in (1, 2, 11, 12, 25, 26):
        now[0] = float(t)
        p.update(10)
    p.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    # lines only when >= 10 s passed since the previous one: at t=11 (30 done) and t=25 (50 done)
    assert lines == ["trajsig track: tracking 30/150 pairs (20 %), 11 s",
                     "trajsig track: tracking 50/150 pairs (33 %), 25 s"]


def test_short_step_and_disabled_write_nothing() -> None:
    out = io.StringIO()
    for x in pg.track(range(5), "describing", "trajectories", stream=out, interval=10.0):
        assert x in range(5)
    with pg.Progress(3, "x", stream=out, interval=0.0, enabled=False) as p:
        p.update(3)
    assert out.getvalue() == ""


def test_terminal_gets_a_bar_that_is_removed(monkeypatch: pytest.MonkeyPatch) -> None:
    out = _Tty()
    with pg.Progress(4, "rendering", "pairs", stream=out) as p:
        assert p._bar is not None
        p.update(4)
    text = out.getvalue()
    assert "rendering" in text and "\r" in text  # tqdm redraws in place on a terminal


def test_command_name_prefix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pg, "_command", "trajsig learn")
    p = pg.Progress(None, "describing", "trajectories", stream=io.StringIO())
    p.n = 7
    assert p.status_line().startswith("trajsig learn: describing 7 trajectories, ")
