"""Bad input is refused by name, in one line, before any set-up; cross-field and derived values obey the
same limits; probe names are safe history columns (lines and cuts: tests/test_lines_and_cuts.py)."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from particle.core.cli import main
from particle.core.output import read_history, read_units
from particle.core.run import simulate
from particle.core.scene import BETA_RANGE, SceneError, load_scene, parse_scene
from particle.core.scene import schema as S
from conftest import ROOT, SCENES, T1

SHORT = ["--set", "solver.t_end=2e-4", "--set", "output.frames_every=0", "--quiet"]
PLATE = SCENES / "tension_plate.toml"


def one_line_error(capsys, field: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("error:") and field in err, err
    return err


def raw_of(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def write_toml(path: Path, raw: dict) -> Path:
    """A minimal TOML writer (tables of scalars, lists and inline tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
        return repr(float(v)) if isinstance(v, float) else str(v)

    def key(k):
        return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else value(k)
    lines = []
    for k, v in raw.items():
        if not isinstance(v, dict):
            lines.append(f"{key(k)} = {value(v)}")
    for k, v in raw.items():
        if isinstance(v, dict):
            if all(isinstance(x, dict) for x in v.values()) and v and k not in ("solver", "output", "units"):
                for n, t in v.items():
                    lines.append(f"[{key(k)}.{key(n)}]")
                    lines += [f"{key(a)} = {value(b)}" for a, b in t.items()]
            else:
                lines.append(f"[{key(k)}]")
                lines += [f"{key(a)} = {value(b)}" for a, b in v.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def tiny_scene(**bodies) -> dict:
    """One steel body (size in particles of 10 mm), no supports or loads."""
    nx, ny = bodies.get("shape", (1, 1))
    return {"title": "tiny", "materials": {"steel": {"model": "elastic", "E": 2e11, "nu": 0.3, "density": 7850.0}},
            "bodies": {"b": {"origin": [0.0, 0.0], "size": [nx * 0.01, ny * 0.01], "spacing": 0.01,
                             "thickness": 0.1, "material": "steel"}},
            "solver": {"t_end": 1e-5}, "output": {"frames_every": 0}}


# --- 3. cross-field consistency; derived values under the same limits --------------------------------

def test_tensile_strength_above_compressive_strength_is_refused():
    with pytest.raises(SceneError, match="compressive_strength") as exc:
        load_scene(SCENES / "rc_beam.toml", ["materials.concrete.tensile_strength=4e7"])
    assert exc.value.field == "materials.concrete.tensile_strength"


def test_a_derived_value_obeys_the_limits_of_a_given_one():
    """A derived negative friction angle is refused as an explicit one is."""
    with pytest.raises(SceneError, match="derived") as exc:
        S.number({}, "friction_angle", "materials.c", -8.2, lo=0.0, hi=89.0)
    assert exc.value.field == "materials.c.friction_angle"
    with pytest.raises(SceneError):
        S.number({"friction_angle": -8.2}, "friction_angle", "materials.c", lo=0.0, hi=89.0)


def test_residual_cohesion_above_the_cohesion_is_refused():
    with pytest.raises(SceneError) as exc:
        load_scene(SCENES / "rc_beam.toml", ["materials.concrete.cohesion=1e6",
                                             "materials.concrete.residual_cohesion=2e6"])
    assert exc.value.field == "materials.concrete.residual_cohesion"


# --- 4. probe names ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["energy:kinetic", "t", "a,b", "a\nb", "", "1st", "a b", 'q"'])
def test_unsafe_or_clashing_probe_names_are_refused(name):
    raw = raw_of(T1)
    raw["probes"][name] = {"kind": "displacement", "at": [1.6, 0.2], "component": "y"}
    with pytest.raises(SceneError) as exc:
        parse_scene(raw)
    assert exc.value.field == f"probes.{name}"


@pytest.mark.verification
def test_every_probe_kind_round_trips_through_read_history(tmp_path):
    raw = raw_of(T1)
    raw["solver"]["t_end"] = 2e-4
    raw["output"] = {"history_every": 5, "frames_every": 0}
    kinds = {"displacement": ("x", "y"), "velocity": ("x", "y"), "rotation": ("z",),
             "bond_stress": ("normal_x", "normal_y", "shear_x", "shear_y"),
             "bond_strain": ("normal_x", "normal_y", "shear_x", "shear_y"),
             "particle_stress": ("xx", "yy", "xy"), "section_force": ("normal", "shear"),
             "energy": ("kinetic", "strain", "dissipated", "external", "error")}
    raw["probes"] = {}
    for kind, comps in kinds.items():
        for c in comps:
            p = {"kind": kind, "component": c}
            if kind == "section_force":
                p["line"] = {"x": 1.2}
            elif kind != "energy":
                p["at"] = [1.5, 0.19]
            raw["probes"][f"{kind}.{c}-v_1"] = p
    res = simulate(parse_scene(raw), tmp_path, progress=False)
    h = read_history(tmp_path / "history.csv")
    assert list(h.columns) == ["t", *raw["probes"]]
    assert np.allclose(h["t"], res.t, rtol=1e-9, atol=0)
    for name in raw["probes"]:
        assert np.allclose(h[name], res.columns[name], rtol=1e-9, atol=1e-300), name
    units = read_units(tmp_path / "history.csv")
    assert units["energy.kinetic-v_1"] == "J" and units["displacement.y-v_1"] == "m" and units["t"] == "s"


# --- 10. smaller fixes -------------------------------------------------------------------------------

def test_beta_range_is_the_one_the_scene_format_states():
    text = (ROOT / "docs" / "scenes.md").read_text()
    lo, hi = (float(v) for v in re.search(r"beta in \[([\d.]+), ([\d.]+)\]", text).groups())
    assert (lo, hi) == BETA_RANGE
    load_scene(T1, [f"solver.beta={hi}"])
    with pytest.raises(SceneError) as exc:
        load_scene(T1, [f"solver.beta={hi + 1}"])
    assert exc.value.field == "solver.beta"


def test_quoted_keys_in_set_address_the_existing_entry():
    scene = load_scene(T1, ['bodies."beam".spacing=0.04', "materials.'steel'.nu=0.25"])
    assert list(scene.bodies) == ["beam"] and scene.bodies["beam"].spacing == 0.04
    assert scene.materials["steel"].nu == 0.25


def test_a_typo_in_a_name_suggests_the_nearest_existing_one():
    with pytest.raises(SceneError, match="did you mean 'beam'"):
        load_scene(T1, ["bodies.bem.spacing=0.01"])
    with pytest.raises(SceneError, match="did you mean 'spacing'"):
        load_scene(T1, ["bodies.beam.spaceing=0.01"])


def test_directory_and_binary_scenes_are_named(tmp_path, capsys):
    assert main(["info", str(tmp_path)]) == 2
    assert "is a directory" in one_line_error(capsys, "scene")
    for data in (b"\xff\xfe\x00binary", bytes(range(256)), "title = 'é'".encode("latin-1")):
        (tmp_path / "s.toml").write_bytes(data)
        assert main(["info", str(tmp_path / "s.toml")]) == 2
        assert "UTF-8" in one_line_error(capsys, "scene")


def test_resume_and_out_must_agree_and_the_resume_folder_must_exist(tmp_path, capsys):
    assert main(["run", str(T1), "--resume", str(tmp_path / "a"), "--out", str(tmp_path / "b"), *SHORT]) == 2
    one_line_error(capsys, "flag --out")
    assert main(["run", str(T1), "--resume", str(tmp_path / "nothing"), *SHORT]) == 2
    one_line_error(capsys, "flag --resume")
    assert not (tmp_path / "nothing").exists()


# --- 7. one-line messages, before set-up -------------------------------------------------------------

@pytest.fixture
def no_setup(monkeypatch):
    """Fail if the model is built: these refusals must come before set-up."""
    import particle.pm.solver

    def refuse(*a, **k):
        raise AssertionError("the model was built before the input was refused")
    monkeypatch.setattr(particle.pm.solver, "build_model", refuse)


@pytest.mark.parametrize("make", ["file", "long", "under_file"])
def test_bad_out_is_refused_before_set_up(tmp_path, capsys, no_setup, make):
    out = {"file": tmp_path / "f", "long": tmp_path / ("x" * 300), "under_file": tmp_path / "f" / "sub"}[make]
    (tmp_path / "f").write_text("not a folder")
    assert main(["run", str(T1), "--out", str(out), *SHORT]) == 2
    one_line_error(capsys, "flag --out")


def test_unwritable_out_is_refused_before_set_up(tmp_path, capsys, no_setup, monkeypatch):
    import os
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if str(p).startswith(str(tmp_path)) else real(p, m))
    assert main(["run", str(T1), "--out", str(tmp_path / "ro"), *SHORT]) == 2
    assert "not writable" in one_line_error(capsys, "flag --out")


def test_zero_threads_refused_before_set_up(tmp_path, capsys, no_setup):
    assert main(["run", str(T1), "--out", str(tmp_path), "--threads", "0", *SHORT]) == 2
    one_line_error(capsys, "flag --threads")


@pytest.mark.parametrize("case", ["all_fixed", "one_particle", "one_row_normal_y"])
def test_degenerate_models_get_one_line(tmp_path, capsys, case):
    raw = tiny_scene(shape=(1, 1) if case == "one_particle" else (4, 1 if case == "one_row_normal_y" else 3))
    if case == "all_fixed":
        raw["supports"] = {"all": {"kind": "fixed", "select": {"box": [-1.0, -1.0, 1.0, 1.0]}}}
        field = "supports"
    elif case == "one_particle":
        field = "bodies.b.spacing"
    else:
        raw["probes"] = {"s": {"kind": "bond_stress", "at": [0.01, 0.005], "component": "normal_y"}}
        field = "probes.s.component"
    scene = write_toml(tmp_path / "s.toml", raw)
    assert main(["run", str(scene), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    one_line_error(capsys, f"'{field}'")


@pytest.mark.parametrize("case", ["all_fixed", "one_particle", "one_row_normal_y"])
def test_degenerate_models_on_the_fem_get_one_line_or_run(tmp_path, capsys, case):
    raw = tiny_scene(shape=(1, 1) if case == "one_particle" else (4, 1 if case == "one_row_normal_y" else 3))
    if case == "all_fixed":
        raw["supports"] = {"all": {"kind": "fixed", "select": {"box": [-1.0, -1.0, 1.0, 1.0]}}}
    elif case == "one_row_normal_y":
        raw["probes"] = {"s": {"kind": "bond_stress", "at": [0.01, 0.005], "component": "normal_y"}}
    scene = write_toml(tmp_path / "s.toml", raw)
    code = main(["run", str(scene), "--out", str(tmp_path / "o"), "--quiet", "--solver", "fem"])
    if case == "all_fixed":
        assert code == 2
        one_line_error(capsys, "'supports'")
    elif code != 0:
        assert code == 2
        assert re.search(r"scene field '[^']+'", one_line_error(capsys, "scene field"))


def test_fem_resource_estimate_refuses_a_huge_mesh_before_meshing(tmp_path, capsys, monkeypatch):
    import reference_fem.solve as fem
    monkeypatch.setattr(fem, "build_model", lambda *a, **k: pytest.fail("meshed before the estimate"))
    assert main(["run", str(T1), "--out", str(tmp_path), "--solver", "fem", "--set", "solver.dt=1e-6",
                 "--set", "bodies.beam.spacing=0.0001", *SHORT]) == 2
    assert "FEM dofs" in one_line_error(capsys, "'bodies.beam.spacing'")


def test_fem_resource_estimate_counts_the_mesh_it_builds():
    from reference_fem.mesh import build_mesh
    from reference_fem.resources import counts, estimate
    for element in ("quad1", "quad2", "hex1"):
        scene = load_scene(T1, [f'solver.fem_element="{element}"', "bodies.beam.spacing=0.04"])
        c, fm = counts(scene), build_mesh(scene)
        assert (c["elements"], c["nodes"], c["dofs"]) == (fm.n_elements, fm.n_nodes, fm.n_dofs)
    est = estimate(load_scene(T1, ['solver.method="fem"']))
    assert est["dt_estimate"] > 0 and est["steps_estimate"] > 0 and est["memory_estimate_mb"] > 0


@pytest.mark.parametrize("damage", ["empty", "truncated", "bitflip", "garbage"])
def test_damaged_checkpoint_is_refused_by_name(tmp_path, capsys, damage):
    sets = ["--set", "solver.t_end=1e-4", "--set", "output.frames_every=0", "--set", "output.checkpoint_every=10",
            "--quiet"]
    assert main(["run", str(T1), "--out", str(tmp_path), *sets]) == 0
    ck = tmp_path / "checkpoint.npz"
    data = bytearray(ck.read_bytes())
    if damage == "empty":
        data = b""
    elif damage == "truncated":
        data = data[: len(data) // 2]
    elif damage == "bitflip":
        data[len(data) // 3] ^= 0x10
    else:
        data = b"PK\x03\x04" + bytes(100)
    ck.write_bytes(bytes(data))
    capsys.readouterr()
    assert main(["run", str(T1), "--resume", str(tmp_path), *sets]) == 2
    one_line_error(capsys, "flag --resume")


def test_interrupt_during_set_up_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    import particle.pm.solver

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(particle.pm.solver, "build_model", interrupted)
    assert main(["run", str(T1), "--out", str(tmp_path), *SHORT]) == 130
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and "interrupted" in err
    assert list(tmp_path.iterdir()) == []                   # the set-up had not passed: nothing was written


def test_sigint_during_imports_is_one_line(tmp_path, capsys, monkeypatch):
    """KeyboardInterrupt while the CLI imports the solver modules: one line, exit 130."""
    import sys

    class Interrupting:
        def find_spec(self, name, path=None, target=None):
            if name == "particle.core.run":
                raise KeyboardInterrupt
            return None
    monkeypatch.delitem(sys.modules, "particle.core.run", raising=False)
    monkeypatch.setattr(sys, "meta_path", [Interrupting(), *sys.meta_path])
    assert main(["run", str(T1), "--out", str(tmp_path), *SHORT]) == 130
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and "interrupted" in err


def test_a_sigint_that_a_library_swallows_during_set_up_still_stops_the_run(tmp_path, capsys, monkeypatch):
    """A SIGINT caught by a bare `except:` in the set-up (as a library's optional import can do) ran the
    whole scene to `complete`, exit 0 (seen once in the real-process test below): it is remembered and
    stops the run before the time loop, one line, exit 130."""
    import json
    import os
    import signal
    import time

    from particle.pm import solver as solver_pm
    real = solver_pm.build_model

    def swallowing(scene):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        except BaseException:                       # noqa: B036 (the library's bare except)
            pass
        return real(scene)
    monkeypatch.setattr(solver_pm, "build_model", swallowing)
    assert main(["run", str(T1), "--out", str(tmp_path), *SHORT]) == 130
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and "interrupted" in err
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "interrupted"


@pytest.mark.slow
def test_sigint_to_a_real_process_during_imports_or_set_up(tmp_path):
    """A real process, interrupted as soon as it has created its output folder (it then imports numba
    and builds the model; a 51 200-particle beam, so that the set-up outlasts any scheduling delay of
    this test: T1 at 800 particles could finish its whole run first): one line, exit 130, no traceback."""
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "particle.core.cli", "run", str(T1), "--out", str(out), *SHORT,
                             "--set", "bodies.beam.spacing=0.0025"],
                            cwd=ROOT, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not out.exists() and time.monotonic() - t0 < 60 and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode == 130 and len(err.strip().splitlines()) == 1, (proc.returncode, err)
