"""Users' environments get ranges, set-up and CI get exact pins: every dependency declared in
pyproject.toml is a range there and pinned exactly in constraints.txt, and the pin lies inside
the range."""

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[2]


def _pins() -> dict[str, str]:
    out = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            out[name.lower()] = version
    return out


def test_dependencies_are_ranges_pinned_by_the_constraints_file():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    reqs += [Requirement(r) for extra in project["optional-dependencies"].values() for r in extra]
    pins = _pins()
    for r in reqs:
        assert not any(s.operator == "==" for s in r.specifier), f"{r}: a range, not a pin"
        assert r.name.lower() in pins, f"{r.name} is not pinned in constraints.txt"
        assert Version(pins[r.name.lower()]) in r.specifier, f"{r.name}=={pins[r.name.lower()]}"
    assert pins["torch"] == "2.13.0"
    assert re.search(r"-c constraints\.txt", (ROOT / "Makefile").read_text())
