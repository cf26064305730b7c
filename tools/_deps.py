"""Helpers for the tools/ scripts: the project's dependency list from pyproject.toml.

``python3 tools/_deps.py extras``    -> the optional-dependency group names, comma-separated
``python3 tools/_deps.py bounded``   -> every requirement (runtime + all extras), one a line,
                                        as written (with the project's bounds)
``python3 tools/_deps.py unbounded`` -> every requirement (runtime + all extras), one a line,
                                        with its version specifiers removed (markers kept)

Only the standard library (tomllib, Python >= 3.11), so it runs before any venv exists.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def requirements() -> tuple[list[str], dict[str, list[str]]]:
    """(runtime requirements, {extra: requirements}) as written in pyproject.toml."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    return list(project.get("dependencies", [])), dict(project.get("optional-dependencies", {}))


def unbounded(req: str) -> str:
    """``name[extras] >=a,<b ; marker`` -> ``name[extras] ; marker``."""
    spec, _, marker = req.partition(";")
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*(\[[^\]]*\])?)", spec)
    if m is None:
        raise SystemExit(f"tools/_deps.py: cannot parse requirement {req!r}")
    return m.group(1) + (f" ; {marker.strip()}" if marker.strip() else "")


def main(argv: list[str]) -> int:
    runtime, extras = requirements()
    if argv[1:] == ["extras"]:
        print(",".join(extras))
    elif argv[1:] in (["bounded"], ["unbounded"]):
        seen: list[str] = []
        for r in [*runtime, *(r for group in extras.values() for r in group)]:
            u = unbounded(r) if argv[1] == "unbounded" else r.strip()
            if u not in seen:
                seen.append(u)
        print("\n".join(seen))
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
