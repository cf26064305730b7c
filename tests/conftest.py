"""Shared fixtures. Paths live in ``repo_paths`` (importable from every test folder because
pytest puts this conftest's folder on ``sys.path``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

from repo_paths import SHARED_DATA

# No timed tests (DEVELOPING.md): hypothesis's default 200 ms deadline per example fails a
# correct test on a loaded machine (test_gating hit 324 ms at load ~10), so it is off for every
# property test; speed targets live in bench/.
settings.register_profile("trajsig", deadline=None)
settings.load_profile("trajsig")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data``; the test is skipped when the whole folder is absent (a bare checkout)."""
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data not present")
    return SHARED_DATA

