"""The command line as a whole: help for every command, one-line usage errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from trajsig.cli import COMMAND_MODULES, main

COMMANDS = ("calibrate", "rig", "track", "smooth", "describe", "reproduce", "compare", "run", "demo", "view",
            "import", "learn", "generate", "classify", "batch")


def test_every_contract_command_is_registered():
    assert len(COMMAND_MODULES) == len(COMMANDS)
    for cmd in COMMANDS:
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0


@pytest.mark.parametrize(("argv", "needle"), [
    (["track", "--left", "a", "--right", "b", "-o", "x.csv"], "--rig"),
    (["calibrate", "--left", "a", "--right", "b", "--board", "9-6", "-o", "r.yaml"], "9x6"),
    (["frobnicate"], "invalid choice"),
])
def test_usage_errors_are_one_line(capsys, argv, needle):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and needle in err[0]


def test_broken_pipe_is_quiet(tmp_path):
    """Output piped into a reader that has gone (``trajsig compare a b | head -0``): exit 0, no
    traceback, no error line."""
    from trajsig.signature.curves import helix
    from trajsig.signature.trajectory_io import save_trajectory

    for name in ("a.csv", "b.csv"):
        save_trajectory(helix(n=60).trajectory, tmp_path / name)
    code = "import sys, trajsig.cli as c; sys.exit(c.main(['compare', 'a.csv', 'b.csv']))"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    proc.stdout.close()          # the reader is gone before the command prints anything
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0
    assert "Traceback" not in err and "error" not in err
