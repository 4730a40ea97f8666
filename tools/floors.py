#!/usr/bin/env python3
"""Print pip constraints that pin every dependency in pyproject.toml to its declared floor.

`make test-floors` installs the project with these constraints and runs the tests, so a
floor that is too low (an API the code uses that the floor version lacks) fails CI
instead of a user's install. Every requirement must be written `name>=version`.
"""
from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*>=\s*([0-9][0-9A-Za-z.]*)\s*$")


def floors(pyproject: dict) -> dict[str, str]:
    project = pyproject["project"]
    reqs = list(project.get("dependencies", []))
    for extra in project.get("optional-dependencies", {}).values():
        reqs += extra
    pins: dict[str, str] = {}
    for r in reqs:
        m = REQUIREMENT.match(r)
        if not m:
            raise SystemExit(f"pyproject.toml: requirement {r!r}: expected 'name>=version'")
        name, version = m.group(1).lower(), m.group(2)
        if pins.get(name, version) != version:
            raise SystemExit(f"pyproject.toml: {name} has two floors ({pins[name]}, {version})")
        pins[name] = version
    return pins


def check_installed(pins: dict[str, str]) -> list[str]:
    """The pins this interpreter does not have installed at exactly the floor version."""
    from importlib.metadata import PackageNotFoundError, version
    from packaging.version import Version
    wrong = []
    for name, floor in sorted(pins.items()):
        try:
            have = version(name)
        except PackageNotFoundError:
            wrong.append(f"{name} is not installed (floor {floor})")
            continue
        if Version(have) != Version(floor):
            wrong.append(f"{name} {have} is installed, not the floor {floor}")
    return wrong


def main(argv: list[str]) -> int:
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    pins = floors(tomllib.loads(pyproject.read_text()))
    if argv[1:2] == ["--check"]:
        wrong = check_installed(pins)
        for w in wrong:
            print(f"floors: {w}", file=sys.stderr)
        return 1 if wrong else 0
    for name, version in sorted(pins.items()):
        print(f"{name}=={version}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
