"""The layering, from the source: a core module of `particle/` imports no particle-method internal, and
`reference_fem` imports nothing of `particle` outside the core (imports parsed with ast, including the
ones inside functions). And the solver registry covers every method of the scene schema."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import particle
from particle import solvers
from particle.capabilities import KEYS, STATUSES
from particle.scene import METHODS

ROOT = Path(__file__).resolve().parents[1]
PARTICLE = sorted(p.stem for p in (ROOT / "particle").glob("*.py") if p.stem != "__init__")


def particle_imports(path: Path, package: str) -> set[str]:
    """The modules of `particle` that a source file imports (absolute or relative), by name."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[1] for a in node.names if a.name.startswith("particle.")}
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            inside = node.level > 0 and package == "particle"
            if node.level == 0 and mod.startswith("particle."):
                out.add(mod.split(".")[1])
            elif node.level == 0 and mod == "particle" or inside and not mod:
                out |= {a.name for a in node.names}
            elif inside:
                out.add(mod.split(".")[0])
    return out


def imports_reference_fem(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
        if any(n == "reference_fem" or n.startswith("reference_fem.") for n in names):
            return True
    return False


def test_the_core_is_a_set_of_existing_modules():
    assert set(particle.CORE) <= set(PARTICLE)


@pytest.mark.parametrize("name", particle.CORE)
def test_a_core_module_imports_only_the_core(name):
    path = ROOT / "particle" / f"{name}.py"
    outside = particle_imports(path, "particle") - set(particle.CORE)
    assert not outside, f"particle/{name}.py imports particle-method modules {sorted(outside)}"
    assert not imports_reference_fem(path), f"particle/{name}.py imports reference_fem"


@pytest.mark.parametrize("path", sorted((ROOT / "reference_fem").glob("*.py")), ids=lambda p: p.name)
def test_reference_fem_imports_only_the_core_of_particle(path):
    outside = particle_imports(path, "reference_fem") - set(particle.CORE)
    assert not outside, f"reference_fem/{path.name} imports particle-method modules {sorted(outside)}"


def test_the_import_check_catches_a_violation(tmp_path):
    """The parser sees absolute, relative and function-level imports (so the checks above can fail)."""
    src = tmp_path / "m.py"
    src.write_text("from . import kernels\nfrom .model import build_model\nimport particle.bonds\n"
                   "def f():\n    from particle.lattice import Particles\n    from particle import weights\n")
    assert particle_imports(src, "particle") == {"kernels", "model", "bonds", "lattice", "weights"}
    src.write_text("def f():\n    from reference_fem.solve import simulate\n")
    assert imports_reference_fem(src)


def test_the_registry_has_every_method_and_every_solver_a_full_table():
    assert set(solvers.REGISTRY) == set(METHODS)
    for method in METHODS:
        caps = solvers.get(method).capabilities
        assert caps.solver == method
        assert {caps.status(k) for k in KEYS} <= set(STATUSES)
