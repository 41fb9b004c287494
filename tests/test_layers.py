"""The layering, from the source (imports parsed with ast, including the ones inside functions):

    particle.core       imports nothing else of the project
    particle.pm         the core only          (the particle method and DEM)
    reference_fem       the core only          (the FEM reference)
    particle.analytic   the core and particle.pm (the lattice it describes), no solver reads it
    studies, tests      anything

and no import circle between two modules of the project. The registry covers every method of the scene.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from particle.core import solvers
from particle.core.capabilities import KEYS, STATUSES
from particle.core.scene import METHODS

ROOT = Path(__file__).resolve().parents[1]
PROJECT = ("particle", "reference_fem", "studies")
# layer -> the layers it may import (its own included)
ALLOWED = {
    "particle.core": {"particle.core"},
    "particle.pm": {"particle.core", "particle.pm"},
    "reference_fem": {"particle.core", "reference_fem"},
    "particle.analytic": {"particle.core", "particle.pm", "particle.analytic"},
}
SOURCES = sorted(p for pkg in PROJECT for p in (ROOT / pkg).rglob("*.py"))


def module_of(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, root: Path = ROOT) -> set[str]:
    """The project modules a source file imports, as absolute dotted names (relative imports resolved;
    `from pkg import name` counts as pkg.name)."""
    mod = module_of(path, root)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            out |= {f"{target}.{a.name}" for a in node.names}
    return {m for m in out if m.split(".")[0] in PROJECT}


def layer(name: str) -> str:
    """The layer of a dotted module name: the longest key of ALLOWED it lies in, else its top package."""
    hits = [k for k in ALLOWED if name == k or name.startswith(k + ".")]
    return max(hits, key=len) if hits else name.split(".")[0]


@pytest.mark.parametrize("path", [p for p in SOURCES if layer(module_of(p)) in ALLOWED],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_a_module_imports_only_the_layers_below_it(path):
    own = layer(module_of(path))
    wrong = sorted(m for m in imports(path) if layer(m) not in ALLOWED[own])
    assert not wrong, f"{path.relative_to(ROOT)} ({own}) imports {wrong}; allowed: {sorted(ALLOWED[own])}"


def _graph() -> dict[str, set[str]]:
    mods = {module_of(p): p for p in SOURCES}
    graph = {}
    for m, p in mods.items():
        deps = set()
        for d in imports(p):
            while d and d not in mods:            # `from pkg import name` where name is not a module
                d = d.rpartition(".")[0]
            if d and d != m and not m.startswith(d + "."):     # a package's own __init__ is no circle
                deps.add(d)
        graph[m] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of the graph, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None
    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_two_modules_import_each_other():
    found = _cycle(_graph())
    assert found is None, f"import circle: {' -> '.join(found)}"


def test_the_checks_catch_a_violation(tmp_path):
    """A core module importing a solver (absolute, relative, inside a function) is caught, and so is a circle."""
    core = tmp_path / "particle" / "core"
    core.mkdir(parents=True)
    src = core / "m.py"
    src.write_text("from ..pm import kernels\nfrom .scene import Scene\nimport reference_fem.solve\n"
                   "def f():\n    from particle.pm.model import build_model\n")
    assert module_of(src, tmp_path) == "particle.core.m"
    found = imports(src, tmp_path)
    assert found == {"particle.pm.kernels", "particle.core.scene.Scene", "reference_fem.solve",
                     "particle.pm.model.build_model"}
    assert sorted(m for m in found if layer(m) not in ALLOWED["particle.core"]) == [
        "particle.pm.kernels", "particle.pm.model.build_model", "reference_fem.solve"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_registry_has_every_method_and_every_solver_a_full_table():
    assert set(solvers.REGISTRY) == set(METHODS)
    for method in METHODS:
        caps = solvers.get(method).capabilities
        assert caps.solver == method
        assert {caps.status(k) for k in KEYS} <= set(STATUSES)
