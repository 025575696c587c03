"""The house's layout: imports go one way (docs/architecture.md). Every import in
src/snowmps, function-level ones included, is parsed; a cycle or an import from a lower layer
into a higher one fails, naming the modules."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "snowmps"

# layer of each module (prefix match, longest first): a module may import from its own
# layer and the layers below it, never from a layer above
LAYERS = [
    ("leaf", ["params", "kernel_cache", "memory", "schedules", "progress", "usage", "output.atomic",
              "output.disk", "output.figures", "scenario.errors", "scenario.paths"]),
    ("core", ["state", "operators", "neighbors", "geometry", "physics", "solvers", "settings",
              "model", "walls"]),
    ("step", ["timestep", "stages"]),
    ("case", ["case", "diagnostics", "validity"]),
    ("build", ["scenario", "cases"]),
    ("output", ["output", "checks"]),
    ("run", ["simulation"]),
    ("present", ["plots", "output.report"]),
    ("apps", ["validate", "ensemble"]),
    ("cli", ["cli", "ensemble.cli"]),
]


def _modules() -> dict:
    out = {}
    for f in SRC.rglob("*.py"):
        parts = list(f.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _rank(module: str) -> int:
    best, rank = -1, None
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, rank = len(p), k
    if rank is None:
        raise AssertionError(f"module snowmps.{module} is in no layer of this test")
    return rank


def _imports(modules: dict) -> dict:
    """module -> the snowmps modules it imports (at any depth of its code)."""
    edges = {}
    for name, f in modules.items():
        package = name.split(".") if f.name == "__init__.py" else name.split(".")[:-1]
        found = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[:len(package) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                elif (node.module or "").startswith("snowmps"):
                    target = node.module[len("snowmps."):] if node.module != "snowmps" else ""
                else:
                    continue
                for alias in node.names:
                    full = f"{target}.{alias.name}" if target else alias.name
                    found.add(full if full in modules else target)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("snowmps."):
                        found.add(alias.name[len("snowmps."):])
        edges[name] = {m for m in found if m in modules and m != name and m != ""}
    return edges


def test_every_module_has_a_layer():
    for name in _modules():
        if name:
            _rank(name)


def test_no_import_goes_up_a_layer():
    modules = _modules()
    upward = [f"snowmps.{a} ({LAYERS[_rank(a)][0]}) imports snowmps.{b} "
              f"({LAYERS[_rank(b)][0]})"
              for a, targets in _imports(modules).items() if a
              for b in sorted(targets) if _rank(b) > _rank(a)]
    assert upward == []


def test_no_import_cycle():
    edges = _imports(_modules())
    cycles, state = [], {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                cycles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert cycles == []


def test_the_check_sees_a_cycle_and_an_upward_import(tmp_path, monkeypatch):
    """The test itself can fail: a package with a cycle and an upward import."""
    pkg = tmp_path / "snowmps"
    (pkg / "physics").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "physics" / "__init__.py").write_text("")
    (pkg / "state.py").write_text("def f():\n    from .simulation import Simulation\n")
    (pkg / "simulation.py").write_text("from .state import f\n")
    monkeypatch.setattr(__import__(__name__), "SRC", pkg)
    with pytest.raises(AssertionError):
        test_no_import_cycle()
    with pytest.raises(AssertionError):
        test_no_import_goes_up_a_layer()
