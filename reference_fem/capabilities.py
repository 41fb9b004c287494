"""What the FEM reference implements: its capability table (`TABLE`, keyed as `particle.core.capabilities.KEYS`;
`CAPABILITIES["fem"].markdown()` prints it) and the checks of its conditional rows. The registry's
check refuses everything else by name before any computation (`SceneError(field, value, "is not
implemented by the FEM reference (solver fem): ...")`). In short: elastic, elastoplastic (von Mises J2)
and concrete (Rankine crack band, `damage.py`) materials; every support kind on edges and boxes, moving
supports and ramps, notches along mesh lines, symmetry planes, every probe kind (`probes.py`),
checkpoints and `--resume` (the shared driver); refused: composite, the springs' Mohr-Coulomb inputs,
corotational kinematics, a fixed single point, `--threads` other than 1, weaken lines unless every
material is elastic, rigid bodies on a 3-D mesh (a 2-D mesh honours every `rigid` field: `contact.py`). The lattice's beta, weight, radius_factor, boundary and shear_factor do not
apply to a mesh.
"""
from __future__ import annotations

import math

from particle.core.capabilities import CONDITIONAL, HONOURED, KEYS, NOT_APPLICABLE, REFUSED, Capabilities
from particle.core.scene import RIGID_SHAPES, Scene, SceneError

MATERIAL_MODELS = ("elastic", "elastoplastic", "concrete")
CONCRETE_REFUSED = ("cohesion", "friction_angle", "residual_cohesion", "cohesion_fades")   # Mohr-Coulomb shear of the springs
PM_DISCRETISATION = ("beta", "weight", "radius_factor", "boundary", "shear_factor")

TABLE: dict[str, tuple[str, str]] = {
    **{k: (HONOURED, "") for k in KEYS},
    "materials.model=composite": (REFUSED, "the FEM has no layered reinforced-concrete law"),
    "materials.elastoplastic.shear_yield_stress": (CONDITIONAL, "von Mises J2: 0 or yield_stress / sqrt 3 only"),
    "materials.concrete.compressive_strength": (HONOURED, "a limit: compression stays elastic; a run that "
                                                "reaches it stops, naming the field"),
    **{f"materials.concrete.{k}": (REFUSED, "its concrete cracks in tension (Rankine crack band) and is elastic "
                                   "in shear and compression") for k in CONCRETE_REFUSED},
    "supports.kind=fixed": (CONDITIONAL, "on an edge or a box of several node positions (translations); on a "
                            "single point or one node position refused: a node holds no rotation"),
    "notches": (HONOURED, "mesh split along mesh lines (notches.py), in a regularised crack band a slot of the "
                "two elements beside the line (notches.slot); other segments refused there"),
    "weaken": (CONDITIONAL, "only when every material is elastic (a strength factor then changes nothing)"),
    "solver.kinematics": (REFUSED, "small strain only"),
    **{f"solver.{k}": (NOT_APPLICABLE, "the particle method's discretisation: no meaning for a mesh")
       for k in PM_DISCRETISATION},
    "solver.safety": (HONOURED, "<= 0.9 (dt = safety * 2/omega_max); above refused by name in build_model"),
    "--threads": (REFUSED, "the FEM is serial"),
    **{f"rigid.shape={k}": (CONDITIONAL, "penalty contact on the boundary nodes (contact.py) of a 2-D mesh "
                            "(quad1, quad2); a hex mesh refused by name") for k in RIGID_SHAPES},
}


def conditions(scene: Scene, threads: int = 1, resume: bool = False) -> None:
    """The `conditional` rows of TABLE: refuse by name what falls outside them."""
    nf = CAPABILITIES["fem"].refusal
    used = {b.material for b in scene.bodies.values()}
    for name in sorted(used):
        m = scene.materials[name]
        if scene.solver.elastic or m.model != "elastoplastic":
            continue
        tau = m.params.get("shear_yield_stress", 0.0)
        if tau and not math.isclose(tau, m.params["yield_stress"] / math.sqrt(3.0), rel_tol=1e-9):
            raise SceneError(f"materials.{name}.shear_yield_stress", tau, f"{nf}: von Mises J2 sets it to "
                             f"yield_stress / sqrt 3; allowed: 0 or {m.params['yield_stress'] / math.sqrt(3.0):.6g}")
    if scene.weaken and not all_elastic(scene):
        name, w = next(iter(scene.weaken.items()))
        raise SceneError(f"weaken.{name}", {"line": {w.axis: w.at}, "factor": w.factor},
                         f"{nf}: it scales spring strengths; allowed only when every material is elastic")
    if scene.rigid and scene.solver.fem_element.startswith("hex"):
        name, r = next(iter(scene.rigid.items()))
        raise SceneError(f"rigid.{name}", r.shape, f"{nf} on a 3-D mesh (solver.fem_element = "
                         f"{scene.solver.fem_element}): the contact is on the boundary nodes of a 2-D mesh; "
                         "allowed: solver.fem_element quad1, quad2")
    for name, s in scene.supports.items():
        if s.kind == "fixed" and s.select.kind == "point":
            raise SceneError(f"supports.{name}.kind", s.kind, f"{nf} on a single point: a node holds no "
                             "rotation; allowed there: pinned, roller (or select an edge or a box)")


def all_elastic(scene: Scene) -> bool:
    """True when no material of the run has a strength (every model elastic, or solver.elastic)."""
    return scene.solver.elastic or all(m.model == "elastic" for m in scene.materials.values())


CAPABILITIES = {"fem": Capabilities("fem", "the FEM reference", TABLE, conditions)}
