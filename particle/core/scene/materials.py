"""Validation of the `materials` and `bodies` tables: material models and their parameters, composite
(RC) particles, the bodies' shared lattice."""
from __future__ import annotations

import math

from . import schema as S
from .schema import SceneError
from .types import (
    COMPOSITE_KEYS, DERIVED, MATERIAL_CHOICES, MATERIAL_MODELS, MATERIAL_TABLES, RATE_KINDS, SOFTENING, Body, Material,
)


def _material(name: str, d: dict) -> Material:
    """Concrete defaults (Mohr-Coulomb fitted through the uniaxial strengths, Chen 1982):
    cohesion c = sqrt(fc ft) / 2, friction angle phi = asin((fc - ft) / (fc + ft)); after the limit is
    reached the spring slides at it (residual_cohesion = c; a lower value models cohesion loss).
    Tension softening: either `softening_modulus` Es [Pa] (the paper's reading) or `fracture_energy`
    G_F [J/m2] (crack band), exactly one; the other is stored as 0.0 (= not given; fracture_energy = 0
    may also be written, so that an override can switch a scene back to softening_modulus)."""
    p = f"materials.{name}"
    model = S.choice(d, "model", p, (*MATERIAL_MODELS, "composite"), "elastic")
    if model == "composite":
        return Material(name, model, 1.0, 0.0, 1.0, {})          # resolved by _composite once bodies are known
    extra = MATERIAL_MODELS[model]
    S.keys(d, ("model", "E", "nu", "density", *extra, *MATERIAL_CHOICES.get(model, ()),
               *MATERIAL_TABLES.get(model, ())), p)
    E = S.number(d, "E", p, lo=0.0, lo_open=True)
    nu = S.number(d, "nu", p, 0.0, lo=0.0, hi=0.499)
    rho = S.number(d, "density", p, lo=0.0, lo_open=True)
    params = {}
    for k, default in extra.items():
        if default is None:
            params[k] = S.number(d, k, p, lo=0.0, lo_open=True)
        elif default is not DERIVED:
            params[k] = S.number(d, k, p, default, lo=0.0)
    softening = "linear"
    if model == "elastoplastic":
        params["rate_D"], params["rate_q"] = _rate(d, p)
    if model == "concrete":
        params["fracture_energy"] = S.number(d, "fracture_energy", p, 0.0, lo=0.0)
        if ("softening_modulus" in d) == (params["fracture_energy"] > 0.0):
            raise SceneError(f"{p}.softening_modulus" if "softening_modulus" in d else f"{p}.fracture_energy",
                             d.get("softening_modulus", d.get("fracture_energy")),
                             "give exactly one of softening_modulus [Pa] or fracture_energy [J/m2] (> 0)")
        params["softening_modulus"] = (S.number(d, "softening_modulus", p, lo=0.0, lo_open=True)
                                       if "softening_modulus" in d else 0.0)      # 0.0: derived from G_F
        softening = S.choice(d, "softening", p, SOFTENING, "linear")
        if params["fracture_energy"] > 0.0 and params["crack_band_length"] > 0.0:
            raise SceneError(f"{p}.crack_band_length", params["crack_band_length"], "scales softening_modulus only; "
                             "with fracture_energy the band is the lattice's (allowed: 0 or omitted)")
        if softening != "linear" and params["fracture_energy"] == 0.0:
            raise SceneError(f"{p}.softening", softening, "needs fracture_energy (softening_modulus gives a "
                             "linear curve); allowed with softening_modulus: linear")
        fc, ft = params["compressive_strength"], params["tensile_strength"]
        if ft >= fc:
            raise SceneError(f"{p}.tensile_strength", ft,
                             f"must be < compressive_strength ({fc:g}); concrete is weaker in tension")
        params["cohesion"] = S.number(d, "cohesion", p, 0.5 * math.sqrt(fc * ft), lo=0.0)
        params["friction_angle"] = S.number(d, "friction_angle", p, math.degrees(math.asin((fc - ft) / (fc + ft))),
                                            lo=0.0, hi=89.0)
        params["residual_cohesion"] = S.number(d, "residual_cohesion", p, params["cohesion"], lo=0.0,
                                               hi=params["cohesion"])
        params["cohesion_fades"] = S.boolean(d, "cohesion_fades", p, True)
    return Material(name, model, E, nu, rho, params, softening)


def _rate(d: dict, p: str) -> tuple[float, float]:
    """(D [1/s], q [-]) of the material's `rate` table, or (0.0, 0.0): no rate dependence."""
    if "rate" not in d:
        return 0.0, 0.0
    r = S.table(d["rate"], f"{p}.rate")
    kind = S.choice(r, "kind", f"{p}.rate", tuple(RATE_KINDS))
    fields = RATE_KINDS[kind]
    S.keys(r, ("kind", *(f[0] for f in fields)), f"{p}.rate")
    D, q = (S.number(r, key, f"{p}.rate", default, lo=lo, lo_open=True) for key, default, _, lo in fields)
    return D, q


def _composite(name: str, d: dict, materials: dict[str, Material], bodies: dict[str, Body]) -> Material:
    """Steel-concrete composite particles (paper eq. 11-12): area-weighted density, moduli and yield
    stresses over the cross-section (depth x width) of the body that holds the bars, of which
    `bar_area` is steel; for a one-row body that is the particle section A = D b of the paper."""
    p = f"materials.{name}"
    S.keys(d, COMPOSITE_KEYS, p)
    c_name, s_name = S.string(d, "concrete", p), S.string(d, "steel", p)
    for key, n, model in (("concrete", c_name, "concrete"), ("steel", s_name, "elastoplastic")):
        if n not in materials or materials[n].model != model:
            raise SceneError(f"{p}.{key}", n, f"must name a material with model = '{model}'")
    con, st = materials[c_name], materials[s_name]
    rate = {"kind": "cowper_symonds", "D": st.params["rate_D"], "q": st.params["rate_q"]}
    for key, value in (("hardening_modulus", st.params["hardening_modulus"]), ("rate", rate if rate["q"] else 0.0)):
        if value:
            raise SceneError(f"materials.{s_name}.{key}", value,
                             f"is not used by the composite material '{name}' (eq. 11-12 smear a perfectly "
                             "plastic steel); allowed: not given")
    users = [b for b in bodies.values() if b.material == name]
    if len({b.size[1] for b in users}) > 1:
        raise SceneError(f"{p}.bar_area", d.get("bar_area"), "the bodies of one composite material must be equally deep")
    ref = users[0] if users else next(iter(bodies.values()))
    area = ref.size[1] * ref.thickness                 # the bars are smeared over the body's depth
    a_s = S.number(d, "bar_area", p, lo=0.0, lo_open=True, hi=area)
    a_c = area - a_s

    def mix(vc: float, vs: float) -> float:
        return (vc * a_c + vs * a_s) / area
    fy = st.params["yield_stress"]
    params = {
        "tensile_yield": S.number(d, "tensile_yield", p, mix(con.params["tensile_strength"], fy), lo=0.0, lo_open=True),
        "compressive_yield": S.number(d, "compressive_yield", p, mix(con.params["compressive_strength"], fy),
                                      lo=0.0, lo_open=True),
        "shear_yield_stress": S.number(d, "shear_yield_stress", p, 0.0, lo=0.0),
        "bar_area": a_s, "section_area": area,
    }
    return Material(name, "composite",
                    S.number(d, "E", p, mix(con.E, st.E), lo=0.0, lo_open=True),
                    S.number(d, "nu", p, mix(con.nu, st.nu), lo=0.0, hi=0.499),
                    S.number(d, "density", p, mix(con.density, st.density), lo=0.0, lo_open=True), params)


def _body(name: str, d: dict, materials: dict[str, Material]) -> Body:
    p = f"bodies.{name}"
    S.keys(d, ("origin", "size", "spacing", "thickness", "material"), p)
    origin = S.vector(d, "origin", p, 2, (0.0, 0.0))
    size = S.vector(d, "size", p, 2)
    for k, v in zip("xy", size):
        if v <= 0:
            raise SceneError(f"{p}.size", list(size), "both lengths must be > 0")
    spacing = S.number(d, "spacing", p, lo=0.0, lo_open=True)
    for k, v in zip("xy", size):
        n = v / spacing
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
            raise SceneError(f"{p}.spacing", spacing,
                             f"must divide the body size {list(size)} into a whole number of particles "
                             f"({k}: {n:.6g} particles)")
    thickness = S.number(d, "thickness", p, lo=0.0, lo_open=True)
    material = S.string(d, "material", p)
    if material not in materials:
        raise SceneError(f"{p}.material", material, f"must name a material: {', '.join(materials)}")
    return Body(name, origin, size, spacing, thickness, material)


def _check_bodies(bodies: dict[str, Body]) -> None:
    """All bodies share one lattice (spacing, thickness, aligned origins) and do not overlap."""
    items = list(bodies.values())
    ref = items[0]
    for b in items[1:]:
        p = f"bodies.{b.name}"
        if not math.isclose(b.spacing, ref.spacing, rel_tol=1e-9):
            raise SceneError(f"{p}.spacing", b.spacing, f"must equal the spacing of body '{ref.name}' ({ref.spacing:g})")
        if not math.isclose(b.thickness, ref.thickness, rel_tol=1e-9):
            raise SceneError(f"{p}.thickness", b.thickness, f"must equal the thickness of body '{ref.name}'")
        for k in range(2):
            off = (b.origin[k] - ref.origin[k]) / ref.spacing
            if abs(off - round(off)) > 1e-6:
                raise SceneError(f"{p}.origin", list(b.origin), "must lie on the lattice of the first body "
                                 f"(offset a whole number of spacings from {list(ref.origin)})")
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            ox = min(a.origin[0] + a.size[0], b.origin[0] + b.size[0]) - max(a.origin[0], b.origin[0])
            oy = min(a.origin[1] + a.size[1], b.origin[1] + b.size[1]) - max(a.origin[1], b.origin[1])
            if ox > 1e-9 * ref.spacing and oy > 1e-9 * ref.spacing:
                raise SceneError(f"bodies.{b.name}", list(b.origin) + list(b.size), f"overlaps body '{a.name}'")
