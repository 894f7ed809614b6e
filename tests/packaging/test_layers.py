"""The architecture as a test: modules import only from their own layer or below — lazily inside
functions too — following the data flow (logs → readers → simulator → data → models → training
→ filter → evaluation → real time → CLI)."""

import ast
import graphlib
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


def _module_graph() -> dict[str, set[str]]:
    """Every aeroio module (a package as its ``__init__``) and the aeroio modules it imports,
    anywhere in it (lazy and type-checking imports included)."""
    mods = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                deps.update(f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods
                            else node.module for a in node.names)
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def test_no_modules_import_each_other_around_a_circle():
    """Within a layer too: a circle of imports (say the filter's runner → its kernel → a sensor
    → the runner) means no module of it can be read, tested or replaced alone."""
    try:
        graphlib.TopologicalSorter(_module_graph()).prepare()
    except graphlib.CycleError as e:
        raise AssertionError(f"import circle: {' → '.join(e.args[1])}") from None


def test_the_module_graph_sees_imports_of_every_form():
    """The circle test's graph is read right: a known lazy import, a type-only one and a
    ``from package import submodule`` are among its edges."""
    g = _module_graph()
    assert "aeroio.filter.state" in g["aeroio.filter.sensors.mag"]  # under TYPE_CHECKING
    assert "aeroio.filter.kernel" in g["aeroio.filter.ekf"]  # from aeroio.filter import kernel
    assert "aeroio.log.native" in g["aeroio.cli.logs"]  # inside a function
