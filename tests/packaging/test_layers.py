"""The architecture as a test: modules import only from their own layer or below — lazily inside
functions too — following the data flow (logs → readers → simulator → data → models → training
→ filter → evaluation → real time → CLI)."""

import ast
from pathlib import Path

import aeroio

LAYERS = [("errors", "geometry", "files", "tables", "choices"), ("log",), ("readers",), ("sim",),
          ("data",), ("models",), ("train",), ("filter",), ("eval",), ("realtime",),
          ("cli", "__main__")]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
ROOT = Path(aeroio.__file__).parent


def _imports(path: Path) -> set[str]:
    """aeroio subpackages a module imports, anywhere in it."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0
                 else [])
        for n in names:
            parts = n.split(".")
            if parts[0] == "aeroio" and len(parts) > 1:
                out.add(parts[1])
            elif parts[0] == "aeroio" and isinstance(node, ast.ImportFrom):
                out.update(a.name for a in node.names)  # from aeroio import __version__
    return out


def test_every_module_imports_only_its_layer_or_below():
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        own = rel.parts[0].removesuffix(".py")
        if own == "__init__":
            continue
        for dep in _imports(path):
            if dep in RANK and RANK[dep] > RANK[own]:
                bad.append(f"{rel} imports aeroio.{dep}")
    assert not bad, "\n".join(bad)


def test_every_subpackage_has_a_layer():
    pkgs = {p.name.removesuffix(".py") for p in ROOT.iterdir()
            if (p.is_dir() and (p / "__init__.py").exists()) or p.suffix == ".py"}
    assert pkgs - {"__init__"} <= set(RANK), pkgs - set(RANK)
