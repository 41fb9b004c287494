"""The solver registry: `solver.method` -> its `Solver` (simulate, info, capabilities).

`REGISTRY` names, per method, the module that defines it (in its `SOLVERS` dict); modules are
imported on first use, so the core (this module included) depends on no solver and a run of one
solver never imports another. Adding a solver is one module plus one line here (and its name in
`scene.METHODS`; tested to match).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .capabilities import Capabilities
from .driver import Result
from .scene import Scene
from .scene.schema import SceneError

REGISTRY: dict[str, str] = {
    "pm": "particle.pm.solver",          # the particle method
    "dem": "particle.pm.solver",         # its DEM variant (contact neighbours, w = 1)
    "fem": "reference_fem.solver",       # the explicit FEM reference
}


@dataclass(frozen=True)
class Solver:
    """simulate(scene, out, progress, resume, threads) runs a scene (writing to `out` if given);
    info(scene, build_limit) sizes it without running; capabilities is its table; preflight(scene,
    allow_large), if given, refuses a run too large for the machine before anything is allocated."""
    simulate: Callable[[Scene, Path | None, bool, bool, int], Result]
    info: Callable[[Scene, int], dict]
    capabilities: Capabilities
    preflight: Callable[[Scene, bool], None] | None = None


def get(method: str) -> Solver:
    """The registered solver of a method."""
    if method not in REGISTRY:
        raise SceneError("solver.method", method, f"must be one of {', '.join(REGISTRY)}")
    return importlib.import_module(REGISTRY[method]).SOLVERS[method]


def check(scene: Scene, threads: int = 1, resume: bool = False) -> None:
    """Refuse, before any computation, what the scene's solver does not implement (by field and solver)."""
    get(scene.solver.method).capabilities.check(scene, threads, resume)


def simulate(scene: Scene, out: Path | None, progress: bool = True, resume: bool = False,
             threads: int = 1) -> Result:
    """Run a scene on its registered solver, after its capability check."""
    check(scene, threads, resume)
    return get(scene.solver.method).simulate(scene, out, progress, resume, threads)


def info(scene: Scene, build_limit: int) -> dict:
    """Sizes, dt, steps (and the solver's estimates) of a scene, after its capability check."""
    check(scene)
    return get(scene.solver.method).info(scene, build_limit)
