"""Frames that follow one convention: the PM and the FEM write T1 with the same point-data names,
types and units (stated in each file's field data), at the same times (output.frames_dt), and NaN where a
quantity does not exist."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from particle.core.cli import main
from particle.core.output import POINT_UNITS, frame_units
from conftest import T1

FRAMES_DT = 1e-3
QUICK = ["bodies.beam.spacing=0.04", "solver.t_end=0.004", "output.frames_every=0", f"output.frames_dt={FRAMES_DT}",
         "output.history_every=5"]


def frames_of(solver: str, out) -> tuple[list[float], list, float, Path]:
    args = ["run", str(T1), "--out", str(out), "--quiet", "--solver", solver]
    for o in QUICK:
        args += ["--set", o]
    assert main(args) == 0
    series = pv.get_reader(str(out / "frames.pvd"))
    meshes = []
    for t in series.time_values:
        series.set_active_time_value(t)
        meshes.append(series.read()[0])
    return list(series.time_values), meshes, json.loads((out / "summary.json").read_text())["dt"], out


@pytest.fixture(scope="module")
def t1_frames(tmp_path_factory):
    return {s: frames_of(s, tmp_path_factory.mktemp(s)) for s in ("pm", "fem")}


@pytest.mark.verification
def test_pm_and_fem_frames_have_the_same_point_data_names_and_types(t1_frames):
    names = {s: set(m[-1].point_data.keys()) for s, (_, m, _, _) in t1_frames.items()}
    assert names["pm"] == names["fem"] == set(POINT_UNITS)
    for s, (_, meshes, _, _) in t1_frames.items():
        pd = meshes[-1].point_data
        assert pd["displacement"].shape[1] == 3 and pd["velocity"].shape[1] == 3
        assert np.issubdtype(pd["material"].dtype, np.integer), s
        assert np.all(np.isfinite(pd["stress_xx"])) and np.all(np.isfinite(pd["von_mises"])), s
    # quantities a solver does not carry are NaN, not 0: the FEM has no rotation, the PM no per-particle
    # plastic strain or damage, and an elastic FEM no plastic strain either
    assert np.all(np.isnan(t1_frames["fem"][1][-1].point_data["rotation"]))
    assert np.all(np.isnan(t1_frames["pm"][1][-1].point_data["damage"]))
    pm_cells = t1_frames["pm"][1][-1].cell_data
    assert np.issubdtype(pm_cells["cell_kind"].dtype, np.integer)
    assert np.all(np.isnan(pm_cells["normal_stress"][pm_cells["cell_kind"] == 0]))


@pytest.mark.verification
def test_pm_and_fem_frames_state_the_same_units_for_the_same_names_and_locations(t1_frames):
    """Each T1 frame, read with meshio and with pyvista, states a unit for every array it holds; the point
    data of the PM and the FEM agree in name and unit, and a name both write as cell data too has one unit."""
    import meshio
    stated = {}
    for s, (_, meshes, _, out) in t1_frames.items():
        last = sorted((out / "frames").glob("frame_*.vtu"))[-1]
        m = meshio.read(last)
        u = frame_units(m)
        assert u == frame_units(pv.read(last)) == frame_units(meshes[-1]), s
        assert set(u["point_data"]) == set(m.point_data), s
        assert set(u["cell_data"]) == set(m.cell_data), s
        assert all(isinstance(v, str) and v for loc in u.values() for v in loc.values()), s
        stated[s] = u
    assert stated["pm"]["point_data"] == stated["fem"]["point_data"] == POINT_UNITS
    assert stated["pm"]["point_data"]["displacement"] == "m" and stated["fem"]["point_data"]["von_mises"] == "Pa"
    for name in set(stated["pm"]["cell_data"]) & set(stated["fem"]["cell_data"]):
        assert stated["pm"]["cell_data"][name] == stated["fem"]["cell_data"][name], name


def test_a_frame_array_without_a_unit_is_refused_by_name(tmp_path):
    from particle.core.output import FrameWriter
    with pytest.raises(ValueError, match="crack_width"):
        FrameWriter(tmp_path).write(0.0, np.zeros((2, 2)), [("vertex", np.arange(2)[:, None])],
                                    {"displacement": np.zeros((2, 3)), "crack_width": np.zeros(2)}, {},
                                    {"displacement": "m"})


def test_every_spring_law_state_variable_has_a_unit():
    from particle.pm.frames import STATE_UNITS
    from particle.pm.laws import LAWS
    assert LAWS
    for law in LAWS.values():
        assert set(law.state_names) <= set(STATE_UNITS), law.name


@pytest.mark.verification
def test_pm_and_fem_frames_fall_at_the_same_times(t1_frames):
    (t_pm, _, dt_pm, _), (t_fem, _, dt_fem, _) = t1_frames["pm"], t1_frames["fem"]
    assert len(t_pm) == len(t_fem) == 5                  # 0, 1, 2, 3 ms and the last step (4 ms)
    want = np.array([0.0, 1e-3, 2e-3, 3e-3])
    for t, dt in ((t_pm, dt_pm), (t_fem, dt_fem)):     # the first step at or after each multiple
        assert np.all(np.asarray(t[:4]) >= want * (1 - 1e-9)) and np.all(np.asarray(t[:4]) < want + dt)
    assert np.allclose(t_pm, t_fem, rtol=0, atol=max(dt_pm, dt_fem))


@pytest.mark.verification
def test_pm_and_fem_frames_agree_on_the_midspan_deflection(t1_frames):
    """Same names, same meaning: the displacement at the load point of the last frame agrees within 10 %
    between the two solvers (they differ by discretisation and the lattice's model form, a few %)."""
    def midspan(mesh):
        k = np.argmin(np.linalg.norm(mesh.points[:, :2] - [1.6, 0.1], axis=1))
        return mesh.point_data["displacement"][k, 1]
    ups = [midspan(t1_frames[s][1][2]) for s in ("pm", "fem")]
    assert ups[0] < 0 and ups[1] < 0 and abs(ups[0] / ups[1] - 1) < 0.10


@pytest.mark.parametrize("what, steps", [("history", 3), ("frames", 5)])
def test_an_interval_in_seconds_and_in_steps_together_is_refused_by_name(what, steps):
    from particle.core.scene import SceneError, load_scene
    with pytest.raises(SceneError) as exc:
        load_scene(T1, [f"output.{what}_every={steps}", f"output.{what}_dt=0.001"])
    assert exc.value.field == f"output.{what}_dt" and f"output.{what}_every" in str(exc.value)


@pytest.mark.verification
def test_a_schedule_in_seconds_picks_the_first_step_at_or_after_each_multiple():
    from particle.core.driver import Every
    dt = 0.3
    every = Every(0, 1.0, dt)                          # multiples of 1 s: steps 0, 4 (1.2 s), 7 (2.1 s), 10 (3.0 s)
    n = np.arange(0, 15)
    assert n[every.hits(n)].tolist() == [0, 4, 7, 10, 14]
    assert [every.after(k) for k in (0, 4, 5, 7, 10)] == [4, 7, 7, 10, 14]
    exact = Every(0, 3 * dt, dt)                       # an interval of whole steps: those steps
    assert n[exact.hits(n)].tolist() == n[Every(3).hits(n)].tolist()


def test_every_shipped_scene_that_cracks_writes_frames():
    from particle.core.scene import load_scene
    from conftest import SCENES
    cracking = [p for p in sorted(SCENES.glob("*.toml"))
                if any(m.model == "concrete" for m in load_scene(p).materials.values())]
    assert len(cracking) >= 3                           # B4, the T3 plate, the RC beam
    for path in cracking:
        o = load_scene(path).output
        assert o.frames_every > 0 or o.frames_dt > 0, path.name


def small_frame(rng) -> tuple:
    """(points, cells, point_data, cell_data) of the kinds every solver writes: vertex and line blocks (two line
    blocks, as with a rigid body's outline), 3-component and scalar float arrays with NaN, int32 and int8 arrays."""
    n, m = 7, 5
    cells = [("vertex", np.arange(n)[:, None]), ("line", rng.integers(0, n, (m, 2)).astype(np.int32)),
             ("line", np.array([[0, 1]]))]
    disp = rng.standard_normal((n, 3))
    disp[2, 1] = np.nan
    point_data = {"displacement": disp, "rotation": rng.standard_normal(n), "material": np.arange(n, dtype=np.int32)}
    cell_data = {"cell_kind": [np.zeros(n, np.int8), np.ones(m, np.int8), np.full(1, 2, np.int8)],
                 "normal_stress": [np.full(n, np.nan), rng.standard_normal(m), np.full(1, np.nan)]}
    return rng.standard_normal((n, 3)), cells, point_data, cell_data


@pytest.mark.verification
def test_the_one_pass_vtu_writer_holds_what_meshio_writes_and_every_reader_reads_it_exactly(tmp_path):
    """A frame of the writer (`output.vtu_bytes`: raw appended arrays, the units in FieldData) read back by meshio
    and by VTK (pyvista) gives every array, cell and the units exactly as given, and what meshio reads from the
    same mesh written by meshio's own VTU writer (base64 inline arrays, how frames were written before)."""
    import meshio
    from particle.core.output import vtu_bytes
    points, cells, point_data, cell_data = small_frame(np.random.default_rng(3))
    units = json.dumps({"point_data": {"displacement": "m"}, "cell_data": {"normal_stress": "Pa"}}).encode()
    (tmp_path / "ours.vtu").write_bytes(vtu_bytes(points, cells, point_data, cell_data, {"units": units}))
    meshio.write(tmp_path / "theirs.vtu", meshio.Mesh(points, cells, point_data=point_data, cell_data=cell_data),
                 file_format="vtu", binary=True, compression=None)
    ours, theirs, vtk = (meshio.read(tmp_path / "ours.vtu"), meshio.read(tmp_path / "theirs.vtu"),
                         pv.read(tmp_path / "ours.vtu"))
    assert frame_units(ours) == frame_units(vtk) == json.loads(units)
    assert np.array_equal(ours.points, points) and np.array_equal(vtk.points, points)
    assert [(c.type, c.data.tolist()) for c in ours.cells] == [(c.type, c.data.tolist()) for c in theirs.cells]
    assert np.array_equal(np.concatenate([c.data for c in ours.cells if c.type == "line"]),
                          np.concatenate([c for k, c in cells if k == "line"]))
    assert vtk.n_cells == sum(len(c) for _, c in cells)
    for name, a in point_data.items():
        for mesh in (ours, theirs, vtk):
            got = np.asarray(mesh.point_data[name])
            assert got.dtype == a.dtype and np.array_equal(got, a, equal_nan=True), name
    for name, blocks in cell_data.items():
        want = np.concatenate(blocks)
        for got in (np.concatenate(ours.cell_data[name]), np.concatenate(theirs.cell_data[name]),
                    np.asarray(vtk.cell_data[name])):
            assert got.dtype == want.dtype and np.array_equal(got, want, equal_nan=True), name


def test_the_vtu_writer_refuses_a_cell_type_or_array_type_it_cannot_write_by_name():
    from particle.core.output import vtu_bytes
    points, cells, point_data, cell_data = small_frame(np.random.default_rng(4))
    with pytest.raises(ValueError, match="'polygon'"):
        vtu_bytes(points, [("polygon", np.arange(4)[None, :])], {}, {}, {})
    with pytest.raises(ValueError, match="'broken'.*bool"):
        vtu_bytes(points, cells, {**point_data, "broken": np.ones(len(points), bool)}, cell_data, {})


def test_an_interrupted_frame_leaves_no_file_and_the_series_lists_only_complete_frames(tmp_path, monkeypatch):
    """A signal between writing a frame and renaming it into place (the last moment before it would count):
    no frame file of it, no temporary left; frames.pvd lists complete frames only: the first at once, the
    others within PVD_EVERY_S or when the run ends (`flush`, which the driver calls), never the broken one."""
    import os
    from particle.core import output
    points, cells, point_data, cell_data = small_frame(np.random.default_rng(5))
    units = {"displacement": "m", "rotation": "rad", "material": "-", "cell_kind": "-", "normal_stress": "Pa"}
    monkeypatch.setattr(output, "PVD_EVERY_S", 1e9)     # the second frame within the interval, however loaded
    writer = output.FrameWriter(tmp_path)
    for t in (0.0, 1.0):
        writer.write(t, points, cells, point_data, cell_data, units)
    real = os.replace

    def interrupted(src, dst):
        if str(dst).endswith(".vtu"):
            raise KeyboardInterrupt
        return real(src, dst)
    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        writer.write(2.0, points, cells, point_data, cell_data, units)
    monkeypatch.setattr(os, "replace", real)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["frame_000000.vtu", "frame_000001.vtu"]
    listed = lambda: list(pv.get_reader(str(tmp_path / "frames.pvd")).time_values)
    assert listed() == [0.0]                            # written at the first frame, not yet at the second
    writer.flush()
    assert listed() == [0.0, 1.0]
    monkeypatch.setattr(output, "PVD_EVERY_S", 0.0)     # the interval past: a frame is listed once it is written
    writer.write(3.0, points, cells, point_data, cell_data, units)
    assert listed() == [0.0, 1.0, 3.0]
    series = pv.get_reader(str(tmp_path / "frames.pvd"))
    series.set_active_time_value(1.0)
    assert np.array_equal(series.read()[0].point_data["material"], point_data["material"])
