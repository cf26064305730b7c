"""The install holds: bounded requirements, constraints inside the bounds, README and .ci/run alike."""

from __future__ import annotations

import re
import tomllib

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from repo_paths import REPO_ROOT

ROOT = REPO_ROOT


def _requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = list(project["dependencies"])
    for group in project.get("optional-dependencies", {}).values():
        reqs += group
    return [Requirement(r) for r in reqs]


def _constraints() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not an exact pin"
            pins[canonicalize_name(name)] = version
    return pins


def _setup_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Set up\n", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```\n(.*?)```", section, flags=re.S)]


def test_every_requirement_bounded_and_pinned_inside() -> None:
    pins = _constraints()
    reqs = _requirements()
    assert len(reqs) >= 10
    for req in reqs:
        ops = {s.operator for s in req.specifier}
        assert ">=" in ops and "<" in ops, f"{req}: needs a tested lower and an upper bound"
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is not pinned in constraints.txt"
        assert req.specifier.contains(pins[name]), f"constraints.txt {req.name}=={pins[name]} outside {req}"
    rerun = next(r for r in reqs if canonicalize_name(r.name) == "rerun-sdk")
    assert rerun.specifier.contains("0.46.1") and not rerun.specifier.contains("0.47.0")
    assert not rerun.specifier.contains("0.45.9")


def test_readme_and_ci_install_with_constraints() -> None:
    blocks = _setup_blocks()
    assert len(blocks) == 2
    for b in blocks:
        assert "\n" not in b, "each set-up command is one copy-paste line"
        assert "pip install" in b and "-c constraints.txt" in b, b
    assert blocks[0].endswith("trajsig demo")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert blocks[1] in ci, ".ci/run must run the README's test command verbatim"
