"""README.md against what it describes: its first two commands are the set-up, and the mutation
check's size is the one `.ci/mutants.py` plants."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
ONES = ["", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine"]
TENS = ["", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety"]


def _words(n: int) -> str:
    assert 20 <= n < 100
    return TENS[n // 10] + ("-" + ONES[n % 10] if n % 10 else "")


def _mutants() -> int:
    tree = ast.parse((ROOT / ".ci" / "mutants.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "MUTANTS":
            assert isinstance(node.value, ast.List)
            return len(node.value.elts)
    raise AssertionError(".ci/mutants.py defines no MUTANTS")


def test_the_readme_starts_with_the_two_set_up_commands():
    assert README.startswith("# aeroio\n\n```\nmake demo\nmake test\n```\n")


def test_the_readme_counts_the_mutants_the_check_plants():
    n = _mutants()
    assert f"`.ci/mutants.py`: {_words(n)} planted bugs" in README
    assert re.findall(r"score (\d+)/(\d+)", README) == [(str(n), str(n))]
    assert _words(59) == "fifty-nine" and _words(40) == "forty"


def test_every_mutant_plants_into_the_code_as_it_stands():
    """Each mutant's original text is found exactly once in its file, and each names test files
    that exist: a refactor that moves the text is caught here, in seconds, not by CI's mutation
    run at its end."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("mutants", ROOT / ".ci" / "mutants.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    bad = []
    for name, rel, old, new, tests in m.MUTANTS:
        if (m.SRC / rel).read_text().count(old) != 1 or old == new:
            bad.append(f"{name}: its original is not found once in {rel}")
        bad += [f"{name}: no {t}" for t in tests.split() if t.startswith("tests")
                and not (ROOT / t.split("::")[0]).exists()]
    assert not bad, "\n".join(bad)
