"""Schema fuzz (hypothesis): valid scenes generated from the schema, then mutated (types, ranges,
cross-field consistency, names, geometry that selects nothing), run through the command line
`particle.core.cli.main` with a tiny t_end on every solver. No traceback; every refusal is one line that
names a field; a run that is not refused completes (or is aborted with a reason)."""
from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_bad_input import write_toml

from particle.core.cli import main

D_CHOICES = (0.01, 0.02)


@st.composite
def materials(draw) -> dict:
    model = draw(st.sampled_from(("elastic", "elastoplastic", "concrete")))
    m = {"model": model, "E": draw(st.sampled_from((2e10, 7e10, 2e11))), "nu": draw(st.sampled_from((0.0, 0.2, 0.3))),
         "density": draw(st.sampled_from((2400.0, 7850.0)))}
    if model == "elastoplastic":
        m["yield_stress"] = draw(st.sampled_from((2.5e8, 3.5e8)))
    if model == "concrete":
        fc = draw(st.sampled_from((2e7, 3e7)))
        m.update(compressive_strength=fc, tensile_strength=fc / 10, softening_modulus=draw(st.sampled_from((2e9, 5e9))))
    return m


@st.composite
def selections(draw, lx: float, ly: float, D: float) -> dict:
    kind = draw(st.sampled_from(("point", "box", "edge")))
    if kind == "point":
        return {"point": [draw(st.floats(0, lx)), draw(st.floats(0, ly))]}
    if kind == "box":
        return {"box": [-D, -D, draw(st.floats(D, lx + D)), draw(st.floats(D, ly + D))]}
    edge = draw(st.sampled_from(("top", "bottom", "left", "right")))
    span_len = lx if edge in ("top", "bottom") else ly
    return {"edge": edge, "span": [0.0, span_len]} if draw(st.booleans()) else {"edge": edge}


@st.composite
def scenes(draw, method: str) -> dict:
    """A valid scene: one or two bodies on one lattice, supports, loads, initial velocity, probes."""
    D = draw(st.sampled_from(D_CHOICES))
    nx, ny = draw(st.integers(3, 8)), draw(st.integers(2, 4))
    lx, ly = nx * D, ny * D
    raw = {"title": "fuzz", "materials": {"m": draw(materials())},
           "bodies": {"b": {"origin": [0.0, 0.0], "size": [lx, ly], "spacing": D, "thickness": 0.1, "material": "m"}}}
    if draw(st.booleans()):
        raw["materials"]["m2"] = draw(materials())
        raw["bodies"]["top"] = {"origin": [0.0, ly], "size": [lx, D], "spacing": D, "thickness": 0.1,
                                "material": draw(st.sampled_from(("m", "m2")))}
        ly += D
    raw["supports"] = {"s": {"kind": "pinned", "select": {"edge": "left"}}}
    if draw(st.booleans()):
        raw["supports"]["r"] = {"kind": "roller", "fix": draw(st.sampled_from(("x", "y"))),
                                "select": {"edge": "right"}}
    hist = draw(st.sampled_from(({"kind": "constant"}, {"kind": "step", "start_time": 2e-6},
                                 {"kind": "triangle", "peak_time": 1e-6, "end_time": 3e-6},
                                 {"kind": "table", "points": [[0.0, 0.0], [2e-6, 1.0]]})))
    raw["loads"] = {"p": {"force": draw(st.sampled_from((-1e3, 1e3, 5e4))), "direction": [0.0, -1.0],
                          "select": draw(selections(lx, ly, D)), "history": hist}}
    if draw(st.booleans()):
        raw["initial_velocity"] = {"v": {"select": draw(selections(lx, ly, D)), "value": [0.0, -0.1]}}
    probes = {"u": {"kind": "displacement", "at": [lx, ly], "component": "y"},
              "sec": {"kind": "section_force", "line": {"x": round(nx // 2 * D, 10)}, "component": "shear"},
              "sx": {"kind": "bond_stress", "at": [lx / 2, 0.0], "component": "normal_x"},
              "ke": {"kind": "energy", "component": "kinetic"},
              "ps": {"kind": "particle_stress", "at": [lx / 2, ly / 2], "component": "xy"}}
    keep = draw(st.sets(st.sampled_from(sorted(probes)), min_size=1, max_size=3))
    raw["probes"] = {k: probes[k] for k in sorted(keep)}
    if draw(st.booleans()):
        raw["weaken"] = {"w": {"line": {"x": round(nx // 2 * D, 10)}, "factor": draw(st.sampled_from((0.0, 0.5)))}}
    raw["solver"] = {"method": method, "t_end": 4e-6, "beta": draw(st.sampled_from((1.0, 2.0, 4.0)))}
    raw["output"] = {"history_every": 1, "frames_every": draw(st.sampled_from((0, 2)))}
    return raw


def _paths(d: dict, prefix: tuple = ()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


BAD = st.one_of(st.just("text"), st.just(True), st.just([]), st.just({}), st.just(-1.0), st.just(0.0),
                st.just(1e300), st.just(-1e300), st.just(1e-300), st.just([1.0]), st.just([1.0, 2.0, 3.0]),
                st.integers(-5, 5), st.just({"x": 1.0}))


INVALID = ("cross", "name", "select_nothing", "line_on_face", "degenerate")     # always make the scene invalid


@st.composite
def mutations(draw, raw: dict) -> tuple[dict, str | None]:
    """One to three mutations of a valid scene; with a single mutation of an INVALID kind, also the
    field (prefix) that its refusal must name ("" = any field)."""
    raw = copy.deepcopy(raw)
    n = draw(st.integers(1, 3))
    expect = None
    for _ in range(n):
        kind = draw(st.sampled_from(("value", "delete", "unknown", *INVALID)))
        if kind in ("value", "delete", "unknown"):
            path = draw(st.sampled_from(sorted(_paths(raw))))
            node = raw
            for k in path[:-1]:
                node = node[k]
            if kind == "value":
                node[path[-1]] = draw(BAD)
            elif kind == "delete":
                del node[path[-1]]
            elif isinstance(node.get(path[-1]), dict):
                node[path[-1]]["colour"] = 1
        elif not _intact(raw):
            continue
        elif kind == "cross":
            m = raw["materials"]["m"]
            choice = draw(st.sampled_from(("strengths", "residual", "history", "box")))
            if choice in ("strengths", "residual"):
                m.update(model="concrete", compressive_strength=3e7, tensile_strength=3e6, softening_modulus=2e9)
                for k in ("yield_stress",):
                    m.pop(k, None)
                if choice == "strengths":
                    m["tensile_strength"] = 2 * m["compressive_strength"]
                else:
                    m.update(cohesion=1e6, residual_cohesion=2e6)
                expect = "materials.m."
            elif choice == "history":
                raw["loads"]["p"]["history"] = {"kind": "triangle", "peak_time": 3e-6, "end_time": 1e-6}
                expect = "loads.p.history"
            else:
                raw["loads"]["p"]["select"] = {"box": [1.0, 1.0, 0.0, 0.0]}
                expect = "loads.p.select"
        elif kind == "name":
            bad = draw(st.sampled_from(("t", "energy:kinetic", "a,b", "x\ny", "", "9lives", "sp ace")))
            raw["probes"][bad] = {"kind": "energy", "component": "strain"}
            expect = "probes."
        elif kind == "select_nothing":
            raw["loads"]["p"]["select"] = draw(st.sampled_from(({"box": [5.0, 5.0, 6.0, 6.0]},
                                                                {"edge": "top", "span": [7.0, 8.0]},
                                                                {"point": [9.0, 9.0]})))
            expect = "loads.p.select"
        elif kind == "line_on_face":            # on a face, or through the first centres: cuts no bond
            x = draw(st.sampled_from((0.0, 0.5 * raw["bodies"]["b"]["spacing"])))
            if draw(st.booleans()):
                raw.setdefault("weaken", {})["face"] = {"line": {"x": x}, "factor": 0.5}
                expect = "weaken.face.line"
            else:
                raw["probes"]["face"] = {"kind": "section_force", "line": {"x": x}}
                expect = "probes.face.line"
        else:                                   # a model without a bond, a free dof or a vertical bond
            choice = draw(st.sampled_from(("one_particle", "all_fixed", "one_row")))
            b = raw["bodies"]["b"]
            if choice == "all_fixed":
                raw["supports"]["all"] = {"kind": "fixed", "select": {"box": [-1.0, -1.0, 1.0, 1.0]}}
            else:
                raw["bodies"] = {"b": b}
                b["size"] = [b["spacing"], b["spacing"]] if choice == "one_particle" else [b["size"][0], b["spacing"]]
                raw["supports"] = {}
                raw["loads"]["p"]["select"] = {"edge": "top"}
                raw["probes"] = {"sy": {"kind": "bond_stress", "at": [0.0, 0.0], "component": "normal_y"}}
                raw.pop("initial_velocity", None)
                raw.pop("weaken", None)
            expect = ""
        solver = raw.get("solver") if isinstance(raw.get("solver"), dict) else {}       # a mutation may replace it
        if kind in ("line_on_face", "degenerate") and solver.get("method") == "fem":
            expect = None               # the FEM reads lines and stresses on its own mesh (see the report)
    return raw, (expect if n == 1 else None)


def _intact(raw: dict) -> bool:
    """The parts the INVALID mutations edit are still there and of the generated types."""
    try:
        return (isinstance(raw["materials"]["m"], dict) and isinstance(raw["bodies"]["b"]["spacing"], float)
                and isinstance(raw["bodies"]["b"]["size"], list) and isinstance(raw["loads"]["p"], dict)
                and isinstance(raw["probes"], dict) and isinstance(raw["supports"], dict))
    except (KeyError, TypeError):
        return False


def run_cli(raw: dict, capsys, expect: str | None = None) -> None:
    """Run through the CLI: exit 0, 1 (aborted, with a reason) or 2 (one line naming a field); with
    `expect`, a refusal naming a field that starts with it."""
    with tempfile.TemporaryDirectory() as tmp:
        scene = write_toml(Path(tmp) / "scene.toml", raw)
        capsys.readouterr()
        rc = main(["run", str(scene), "--out", str(Path(tmp) / "out"), "--quiet"])
        err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("warning:")]
    assert rc in (0, 1, 2), rc
    if expect is not None:
        assert rc == 2 and err and err[0].startswith(f"error: scene field '{expect}"), (expect, err)
    if rc == 2:
        assert len(err) == 1 and err[0].startswith("error: scene field '"), err
    elif rc == 1:
        assert err and err[-1].startswith("reason: "), err
    else:
        assert not err, err


FUZZ = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                       HealthCheck.data_too_large])


@pytest.mark.parametrize("method", ["pm", "dem"])
@FUZZ
@given(data=st.data())
def test_generated_scenes_run_or_are_refused_by_field(method, data, capsys):
    raw = data.draw(scenes(method))
    expect = None
    if data.draw(st.booleans()):
        raw, expect = data.draw(mutations(raw))
    run_cli(raw, capsys, expect)


@pytest.mark.slow
@settings(FUZZ, max_examples=12)
@given(data=st.data())
def test_generated_scenes_on_the_fem_run_or_are_refused_by_field(data, capsys):
    raw = data.draw(scenes("fem"))
    expect = None
    if data.draw(st.booleans()):
        raw, expect = data.draw(mutations(raw))
    run_cli(raw, capsys, expect)


@pytest.mark.parametrize("method", ["pm", "dem", "fem"])
def test_the_generator_makes_scenes_that_run(method, capsys):
    """The generator's simplest scene completes on every solver, so the fuzz is not only refusals."""
    raw = _simplest(method)
    run_cli(raw, capsys)


def _simplest(method: str) -> dict:
    return {"title": "fuzz", "materials": {"m": {"model": "elastic", "E": 2e10, "nu": 0.0, "density": 2400.0}},
            "bodies": {"b": {"origin": [0.0, 0.0], "size": [0.03, 0.02], "spacing": 0.01, "thickness": 0.1,
                             "material": "m"}},
            "supports": {"s": {"kind": "pinned", "select": {"edge": "left"}}},
            "loads": {"p": {"force": -1e3, "direction": [0.0, -1.0], "select": {"point": [0.0, 0.0]},
                            "history": {"kind": "constant"}}},
            "probes": {"ke": {"kind": "energy", "component": "kinetic"}},
            "solver": {"method": method, "t_end": 4e-6, "beta": 1.0}, "output": {"history_every": 1, "frames_every": 0}}
