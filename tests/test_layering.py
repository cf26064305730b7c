"""The import directions of CONTRACTS.md: math packages stay free of OpenCV and Rerun."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"calibration", "capture", "signature", "reproduce", "trajsig"}
ALLOWED = {
    "signature": {"signature"},
    "reproduce": {"reproduce", "signature"},
    "calibration": {"calibration"},
    "capture": {"capture", "calibration", "signature"},
    "trajsig": OURS,
}
FORBIDDEN_THIRD_PARTY = {
    "signature": {"cv2", "rerun"},
    "reproduce": {"cv2", "rerun", "pywt", "sklearn"},
    "calibration": {"rerun"},
    "capture": {"rerun"},
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_import_directions(package: str) -> None:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"package {package} has no modules"
    for f in files:
        imported = _imports(f)
        bad_ours = (imported & OURS) - ALLOWED[package]
        bad_3rd = imported & FORBIDDEN_THIRD_PARTY.get(package, set())
        assert not bad_ours, f"{f.relative_to(ROOT)} imports {sorted(bad_ours)}"
        assert not bad_3rd, f"{f.relative_to(ROOT)} imports {sorted(bad_3rd)}"
