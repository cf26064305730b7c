"""Paths every test may need: the repository root and the real data beside the checkout.

``tests/conftest.py`` puts this folder on ``sys.path``, so any test, in any sub-folder, can
``from repo_paths import REPO_ROOT, SHARED_DATA``.
"""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
#: ``../shared/data`` next to the checkout (see shared/data/README.md for what each folder holds).
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"
