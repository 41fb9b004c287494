"""The FEM reference as a solver of the registry (`particle.core.solvers`): the run (`solve`), its resource
estimate made without meshing (`resources`), `info` and the preflight check, and its capability table."""
from __future__ import annotations

from particle.core.resources import check, warnings
from particle.core.scene import Scene
from particle.core.solvers import Solver
from .capabilities import CAPABILITIES
from .resources import estimate
from .solve import _simulate, build_model


def info(scene: Scene, build_limit: int = 0) -> dict:
    """The estimates of `resources.estimate` (made without meshing), then the sizes, dt and steps of the FEM
    model of a scene, without running it; the mesh is built only up to 20 x `build_limit` dofs."""
    est = {"scene": scene.title, "method": "fem", **estimate(scene), "warnings": warnings(scene)}
    if build_limit and est["dofs"] > 20 * build_limit:
        return {**est, "note": f"the mesh is not built above {20 * build_limit} dofs; the values are estimates"}
    model = build_model(scene)
    return est | {"element": scene.solver.fem_element, "nodes": model.fm.n_nodes, "elements": model.fm.n_elements,
                  "dofs": model.fm.n_dofs, "dt": model.dt, "steps": model.steps, "omega_max": model.omega_max}


def preflight(scene: Scene, allow_large: bool = False) -> None:
    """Refuse a scene whose memory or step estimate (`resources.estimate`) exceeds the machine, before meshing."""
    check(estimate(scene), allow_large)


SOLVERS = {"fem": Solver(_simulate, info, CAPABILITIES["fem"], preflight)}
