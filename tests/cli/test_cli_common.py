"""Small shared pieces of the command line (trajsig/cli_common.py)."""

from __future__ import annotations

import warnings

from trajsig.cli_common import warnings_as_lines


def test_warnings_become_one_line_each_and_the_filter_is_restored(capsys):
    before = warnings.filters[:]
    with warnings_as_lines("run"):
        warnings.warn("first\u00a0thing", UserWarning, stacklevel=1)
        warnings.warn("first\u00a0thing", UserWarning, stacklevel=1)   # "always": shown again
        warnings.warn("second", RuntimeWarning, stacklevel=1)
    err = capsys.readouterr().err
    first = "trajsig run: warning: first\u00a0thing"
    assert err.splitlines() == [first, first, "trajsig run: warning: second"]
    assert warnings.filters == before
