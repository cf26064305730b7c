"""The import directions of docs/architecture.md: math packages stay free of OpenCV and Rerun.

One exception, by design (issue 17, docs/safety.md): ``trajsig._fileio`` -- the project's one
atomic writer and output rules -- is a base layer below every stage. Every layer may import it
(``calibration`` and ``signature`` both write files and may not import each other), and it imports
nothing of ours, so the exception cannot create a cycle or an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from repo_paths import REPO_ROOT

ROOT = REPO_ROOT
OURS = {"calibration", "capture", "signature", "reproduce", "trajsig"}
BASE_MODULES = {"trajsig._fileio"}
"""Base-layer modules: importable from every layer, importing nothing of ours."""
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


def _stage(module: str) -> str:
    """The layer a dotted module name belongs to: ``trajsig.signature.x`` -> ``signature``."""
    if module in BASE_MODULES:
        return "_base"
    parts = module.split(".")
    if parts[0] == "trajsig" and len(parts) > 1 and parts[1] in OURS:
        return parts[1]
    return parts[0]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(_stage(a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(_stage(node.module))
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


def test_base_modules_import_nothing_of_ours() -> None:
    for mod in BASE_MODULES:
        f = ROOT / (mod.replace(".", "/") + ".py")
        assert f.is_file(), f
        found = _imports(f) & (OURS | {"_base"})
        assert not found, f"{f.relative_to(ROOT)} imports {sorted(found)}"
    assert (ROOT / "trajsig" / "__init__.py").read_text(encoding="utf-8").count("import") == 0, \
        "trajsig/__init__.py must import nothing (the base layer lives in its package)"


def _top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_stages_are_imported_through_trajsig() -> None:
    """No file imports a stage by a bare top-level name (``import capture``): only ``trajsig``
    is installed, and the bare names belong to other packages on the index."""
    bare = OURS - {"trajsig"}
    for f in sorted(ROOT.rglob("*.py")):
        if ".venv" in f.parts or "build" in f.parts:
            continue
        found = _top_level_imports(f) & bare
        assert not found, f"{f.relative_to(ROOT)} imports {sorted(found)} (use trajsig.<stage>)"


def test_only_trajsig_is_installed(tmp_path: Path) -> None:
    """Outside the repository, the stages import as ``trajsig.X`` and the bare names do not."""
    import subprocess
    import sys

    code = (
        "import importlib, importlib.util\n"
        "import trajsig.calibration, trajsig.capture, trajsig.signature, trajsig.reproduce\n"
        "import trajsig.signature.estimation, trajsig.signature.matching, trajsig.signature.classes\n"
        "print(sorted(n for n in ('calibration', 'capture', 'signature', 'reproduce')\n"
        "             if importlib.util.find_spec(n) is not None))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "PYTHONNOUSERSITE": "1"}, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_every_package_folder_is_installed() -> None:
    """Each folder with an ``__init__.py`` under a stage is a package that pyproject installs."""
    import tomllib

    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    mapping = {folder: name for name, folder in setuptools["package-dir"].items()}
    found = set()
    for folder, name in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([name, *rel.parts]))
    assert found == set(setuptools["packages"]), sorted(found ^ set(setuptools["packages"]))
