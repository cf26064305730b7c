"""`--epipolar-tol`: `trajsig run` and `trajsig track` both default to the tolerance derived from
the rig and the palm size (None in the config); a fixed value only when the user gives one."""

from __future__ import annotations

import pytest

from trajsig.cli import build_parser
from trajsig.commands.run import tracking_config

BASE = ["--left", "l.avi", "--right", "r.avi", "--rig", "rig.yaml"]


@pytest.mark.parametrize("cmd,extra", [("run", ["--out", "o"]), ("track", ["-o", "t.csv"])])
def test_default_is_derived_and_a_given_value_is_kept(cmd: str, extra: list[str]) -> None:
    args = build_parser([cmd]).parse_args([cmd, *BASE, *extra])
    assert args.epipolar_tol is None
    given = build_parser([cmd]).parse_args([cmd, *BASE, *extra, "--epipolar-tol", "3"])
    assert given.epipolar_tol == 3.0
    if cmd == "run":
        assert tracking_config(args).epipolar_tol_px is None
        assert tracking_config(given).epipolar_tol_px == 3.0

