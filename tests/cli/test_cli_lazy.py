"""Lazy sub-command imports: ``trajsig --help``/``--version`` import no sub-command (and so no
numpy, scipy, numba, cv2), and the help table in :mod:`trajsig.cli` matches every module's own
parser."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from trajsig.cli import COMMANDS, build_parser, main

HEAVY = ("numpy", "scipy", "numba", "cv2", "rerun", "trajsig.commands.describe")


def _subparsers(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def test_help_table_matches_the_modules():
    """Every command's stub help is the help its module registers (full parser: all imported)."""
    sub = _subparsers(build_parser())
    registered = {a.dest: a.help for a in sub._choices_actions}
    assert registered == {name: help_text for name, (_, help_text) in COMMANDS.items()}


def test_named_command_is_fully_registered_and_others_are_stubs():
    sub = _subparsers(build_parser(["describe", "x.csv", "-o", "y.npz"]))
    assert sub.choices["describe"].get_default("func") is not None
    assert sub.choices["track"].get_default("func") is None
    assert list(sub.choices) == list(COMMANDS)


@pytest.mark.parametrize("flag", ["--help", "--version"])
def test_top_level_help_imports_no_sub_command(flag):
    code = ("import sys, trajsig.cli as c\n"
            f"try:\n    c.main([{flag!r}])\nexcept SystemExit:\n    pass\n"
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for name in COMMANDS:
        assert f"    {name}" in text
