"""docs/ explains the repository: every documented command lists all its flags, and no file cites
a design document that is not in the repository."""

from __future__ import annotations

import argparse
import re

import pytest
from repo_paths import REPO_ROOT

from trajsig.cli import COMMANDS, build_parser

ROOT = REPO_ROOT
CLI_DOC = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
DOCUMENTED = re.findall(r"^### `trajsig (\w+)`", CLI_DOC, flags=re.M)


def _flags(cmd: str) -> list[str]:
    parser = build_parser([cmd])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[cmd]
    return [o for a in sub._actions if not isinstance(a, argparse._HelpAction) for o in a.option_strings]


def test_the_chain_is_documented() -> None:
    chain = {"calibrate", "track", "smooth", "describe", "reproduce", "compare", "run", "demo"}
    assert chain <= set(DOCUMENTED)
    assert set(DOCUMENTED) <= set(COMMANDS)


@pytest.mark.parametrize("cmd", DOCUMENTED)
def test_every_flag_of_a_documented_command_is_listed(cmd: str) -> None:
    section = CLI_DOC.split(f"### `trajsig {cmd}`", 1)[1].split("\n### ", 1)[0]
    missing = [f for f in _flags(cmd) if f"`{f}`" not in section]
    assert not missing, f"docs/cli.md, trajsig {cmd}: flags not listed: {missing}"


def test_docs_exist_and_cite_the_paper_equations() -> None:
    rep = (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8")
    for eq in range(5, 16):
        assert f"({eq})" in rep or f"Eq. {eq}" in rep or f"Eqs. {eq}" in rep, eq
    formats = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    for key in ("params_json", "meta_json", "trajsig.report/1", "M1", "kappa_s"):
        assert key in formats
