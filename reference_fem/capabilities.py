"""What the FEM reference honours, in one table; `check` refuses everything else by name before any
computation (`SceneError(field, value, "is not implemented by the FEM reference (solver fem); ...")`).

| scene field | FEM |
|---|---|
| materials: elastic; elastoplastic (yield_stress; shear_yield_stress 0 or yield_stress/sqrt 3: von Mises) | honoured |
| materials.elastoplastic: hardening_modulus, rate (Cowper-Symonds) | honoured: linear isotropic hardening, viscoplastic overstress on the equivalent plastic strain rate (`plasticity.j2_hardening`) |
| materials: concrete (E, nu, density, tensile_strength, fracture_energy or softening_modulus, softening, crack_band_length) | honoured: crack-band damage (`damage.py`) |
| materials.concrete.compressive_strength | a limit: compression stays elastic; a run that reaches it stops, naming the field |
| materials.concrete: cohesion, friction_angle, residual_cohesion, cohesion_fades given explicitly | refused (Rankine tension cracking only) |
| materials: composite | refused |
| bodies, loads, initial_velocity, symmetry (x and y planes) | honoured |
| supports: pinned, roller, fixed on an edge or box (translations of all selected nodes) | honoured |
| supports: fixed on a single point (a node holds no rotation) | refused |
| supports.velocity, supports.velocity_ramp | honoured: prescribed displacement v R(t) of the held dofs |
| notches (segments along mesh lines) | honoured: mesh split (`notches.py`); other segments refused there |
| weaken | refused unless every material is elastic (a strength factor then changes nothing in any solver) |
| probes: displacement, velocity, rotation, bond_stress, bond_strain, particle_stress, section_force, energy, opening, reaction | honoured (`probes.py`) |
| solver: method, t_end, dt, safety (<= 0.9), fem_element, fem_refine, elastic, mass_scaling | honoured |
| solver: kinematics = "corotational" | refused (small strain only) |
| solver: beta, weight, radius_factor, boundary, shear_factor | the particle method's discretisation: not used (no meaning for a mesh) |
| output: history_every, frames_every, progress_every | honoured |
| output.checkpoint_every > 0, --threads != 1, --resume | refused |
"""
from __future__ import annotations

import math

from particle.scene import Scene, SceneError

NOT_FEM = "is not implemented by the FEM reference (solver fem)"
MATERIAL_MODELS = ("elastic", "elastoplastic", "concrete")
PROBE_KINDS = ("displacement", "velocity", "rotation", "bond_stress", "bond_strain", "particle_stress",
               "section_force", "energy", "opening", "reaction")
CONCRETE_REFUSED = ("cohesion", "friction_angle", "residual_cohesion", "cohesion_fades")   # Mohr-Coulomb shear of the springs
PM_DISCRETISATION = ("beta", "weight", "radius_factor", "boundary", "shear_factor")


def all_elastic(scene: Scene) -> bool:
    """True when no material of the run has a strength (every model elastic, or solver.elastic)."""
    return scene.solver.elastic or all(m.model == "elastic" for m in scene.materials.values())


def check(scene: Scene, threads: int = 1) -> None:
    """Refuse, by field name, every scene field or option that the FEM reference does not implement."""
    if threads != 1:
        raise SceneError("--threads", threads, f"{NOT_FEM}; allowed: 1")
    if scene.output.checkpoint_every:
        raise SceneError("output.checkpoint_every", scene.output.checkpoint_every, f"{NOT_FEM}; allowed: 0")
    if scene.solver.kinematics != "small":
        raise SceneError("solver.kinematics", scene.solver.kinematics, f"{NOT_FEM}: small strain only; allowed: small")
    used = {b.material for b in scene.bodies.values()}
    for name in sorted(used):
        m = scene.materials[name]
        p = f"materials.{name}"
        if m.model not in MATERIAL_MODELS:
            raise SceneError(f"{p}.model", m.model, f"{NOT_FEM}; allowed: {', '.join(MATERIAL_MODELS)}")
        if scene.solver.elastic:
            continue
        if m.model == "elastoplastic":
            tau = m.params.get("shear_yield_stress", 0.0)
            if tau and not math.isclose(tau, m.params["yield_stress"] / math.sqrt(3.0), rel_tol=1e-9):
                raise SceneError(f"{p}.shear_yield_stress", tau, f"{NOT_FEM}: von Mises J2 sets it to "
                                 f"yield_stress / sqrt 3; allowed: 0 or {m.params['yield_stress'] / math.sqrt(3.0):.6g}")
        if m.model == "concrete":
            raw = scene.raw.get("materials", {}).get(name, {})
            for key in CONCRETE_REFUSED:
                if key in raw:
                    raise SceneError(f"{p}.{key}", raw[key], f"{NOT_FEM}: its concrete cracks in tension "
                                     "(Rankine crack band) and is elastic in shear and compression; allowed: not given")
    if scene.weaken and not all_elastic(scene):
        name, w = next(iter(scene.weaken.items()))
        raise SceneError(f"weaken.{name}", {"line": {w.axis: w.at}, "factor": w.factor},
                         f"{NOT_FEM}: it scales spring strengths; allowed only when every material is elastic")
    for name, s in scene.supports.items():
        if s.kind == "fixed" and s.select.kind == "point":
            raise SceneError(f"supports.{name}.kind", s.kind, f"{NOT_FEM} on a single point: a node holds no "
                             "rotation; allowed there: pinned, roller (or select an edge or a box)")
    for name, p in scene.probes.items():
        if p.kind not in PROBE_KINDS:
            raise SceneError(f"probes.{name}.kind", p.kind, f"{NOT_FEM}; allowed: {', '.join(PROBE_KINDS)}")
