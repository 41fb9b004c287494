"""Scene validation: bad input is refused before any computation, naming the field."""
import pytest

from particle.core.cli import main
from particle.core.scene import SceneError, load_scene, parse_scene
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from conftest import T1, block_scene


@pytest.mark.parametrize("override, field", [
    ("solver.beta=0.5", "solver.beta"),
    ("solver.safety=1.05", "solver.safety"),
    ("materials.steel.E=-1", "materials.steel.E"),
    ("materials.steel.E=0", "materials.steel.E"),
    ('solver.method="sph"', "solver.method"),
    ("bodies.beam.spacing=0.03", "bodies.beam.spacing"),
    ("probes.load_point_v.at=[5.0, 0.1]", "probes.load_point_v.at"),
    ("solver.typo=1", "solver.typo"),
    ('materials.steel.density="heavy"', "materials.steel.density"),
    ("loads.impact.history.end_time=1e-3", "loads.impact.history.end_time"),
])
def test_bad_fields_are_refused_with_their_name(override, field):
    with pytest.raises(SceneError) as exc:
        load_scene(T1, [override])
    assert exc.value.field == field
    assert field in str(exc.value)


def test_overlapping_bodies_are_refused():
    s = block_scene()
    s["bodies"]["c"] = dict(s["bodies"]["b"], origin=[0.05, 0.05])
    with pytest.raises(SceneError, match="overlaps"):
        parse_scene(s)


def test_missing_required_tables_are_named():
    with pytest.raises(SceneError, match="'bodies'"):
        parse_scene({"materials": {"m": {"E": 1.0, "density": 1.0}}, "solver": {"t_end": 1.0}})
    with pytest.raises(SceneError, match="'solver.t_end'"):
        parse_scene({k: v for k, v in block_scene().items() if k != "solver"})


def test_overrides_reach_any_field():
    s = load_scene(T1, ["solver.beta=4", "bodies.beam.spacing=0.01", 'solver.boundary="none"'])
    assert s.solver.beta == 4.0 and s.spacing == 0.01 and s.solver.boundary == "none"


def test_time_step_above_the_stability_limit_is_refused():
    model = build_model(load_scene(T1))
    _, dt_crit = stable_dt(model)
    with pytest.raises(SceneError, match="solver.dt"):
        stable_dt(build_model(load_scene(T1, [f"solver.dt={1.05 * dt_crit}"])))
    dt, _ = stable_dt(build_model(load_scene(T1, [f"solver.dt={0.95 * dt_crit}"])))
    assert dt == pytest.approx(0.95 * dt_crit)


def test_cli_reports_a_scene_error_without_traceback(capsys, tmp_path):
    assert main(["run", str(T1), "--out", str(tmp_path), "--set", "solver.beta=0"]) == 2
    err = capsys.readouterr().err
    assert "solver.beta" in err and "Traceback" not in err
    assert not (tmp_path / "summary.json").exists()


def test_empty_selection_is_refused():
    with pytest.raises(SceneError, match="loads.impact.select"):
        build_model(load_scene(T1, ["loads.impact.select.span=[2.0, 2.1]"]))
