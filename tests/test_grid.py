"""The structured-lattice kernel (particle/pm/grid.py, particle/pm/grid_kernel.py) against the bond-list kernel:
the same forces, energies, stresses and spring state after one call, and the same displacements after
a run of steps, on every shipped scene (symmetry images, ghost n0, weaken lines, notches, several
materials and laws, moving supports); which kernel runs and why it falls back."""
import numpy as np
import pytest

from particle.core.scene import load_scene, parse_scene
from particle.pm import stencil_gen
from particle.pm.integrate import Stepper
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from conftest import SCENES, block_scene

SHIPPED = sorted(p.name for p in SCENES.glob("*.toml"))
RTOL = 1e-12        # forces, energies, stresses after one call (measured: 3e-15 at most)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over max |b| (0 for two empty or zero arrays)."""
    scale = np.abs(b).max(initial=0.0)
    return float(np.abs(a - b).max(initial=0.0) / scale) if scale > 0 else float(np.abs(a).max(initial=0.0))


def one_call(model, U: np.ndarray) -> tuple:
    for g in model.groups:
        g.st[...] = 0.0
    F = np.zeros_like(U)
    energy = model.internal_forces(U, F)
    return F, energy, [g.sn.copy() for g in model.groups], [g.tau.copy() for g in model.groups], \
        [g.st.copy() for g in model.groups]


def compare_one_call(model, U: np.ndarray, kind: str = "structured") -> None:
    """One call of the kernel `kind` (structured or generated) against the bond list: forces, energies,
    stresses and state to RTOL."""
    model.use_kernel(kind)
    assert model.kernel == kind, model.choices
    s = one_call(model, U)
    model.use_kernel("bond_list")
    b = one_call(model, U)
    for k in range(3):
        assert rel(s[0][:, k], b[0][:, k]) <= RTOL, f"force component {k}"
    assert s[1] == pytest.approx(b[1], rel=RTOL, abs=1e-300)
    for sg, bg in zip(s[2] + s[3] + s[4], b[2] + b[3] + b[4]):
        assert rel(sg, bg) <= RTOL


@pytest.mark.verification
@pytest.mark.parametrize("scene_file", SHIPPED)
def test_structured_kernel_gives_the_bond_list_forces_energies_and_state_on_every_shipped_scene(scene_file):
    model = build_model(load_scene(SCENES / scene_file))
    stateless = all(g.law.name == "elastic" for g in model.groups)
    one_stateful = len(model.groups) == 1 and model.groups[0].law.name in stencil_gen.STATEFUL
    assert model.choices["kernel"] == ("generated" if stateless or one_stateful else "bond_list")     # "auto"
    assert stateless or one_stateful or "has state" in model.choices["kernel_fallback_reason"]
    x = model.particles.x
    U = np.column_stack([2e-4 * np.sin(7.0 * x[:, 0]) * x[:, 1], 1e-4 * np.cos(5.0 * x[:, 0] + 3.0 * x[:, 1]),
                         1e-4 * np.sin(11.0 * x[:, 1])])           # bends, stretches, shears (plastic, cracked)
    U += np.random.default_rng(1).standard_normal(U.shape) * 1e-6
    compare_one_call(model, U)


def run_of_steps(scene, kind: str, rounds: int) -> tuple:
    """(U, strain energy, external work, bond stresses, the kernel that ran, the spring state) after `rounds` x 10
    steps of the scene's model on kernel `kind`: 9 in one compiled call, then one Python step that records
    (stresses kept)."""
    model = build_model(scene)
    model.use_kernel(kind)
    stepper = Stepper(model, stable_dt(model)[0])
    for _ in range(rounds):
        stepper.steps(9)
        state = stepper.step(True)
    return stepper.U.copy(), state.strain, stepper.external, model.bond_stress()[0], model.kernel, model.bond_state()


@pytest.mark.verification
@pytest.mark.parametrize("scene_file", SHIPPED)
def test_structured_kernel_gives_the_bond_list_displacements_after_a_run_of_steps(scene_file):
    # 200 steps with a record every 10 (compiled runs, stored stresses); measured max difference 7e-14
    out = {kind: run_of_steps(load_scene(SCENES / scene_file), kind, 20)[:3] for kind in ("structured", "bond_list")}
    (Us, es, ws), (Ub, eb, wb) = out["structured"], out["bond_list"]
    assert np.abs(Ub).max() > 0
    assert rel(Us, Ub) <= 1e-11
    assert es == pytest.approx(eb, rel=1e-11) and ws == pytest.approx(wb, rel=1e-11)


@pytest.mark.verification
@pytest.mark.parametrize("solver", [{"beta": 4.0, "kinematics": "corotational"}, {"method": "dem"},
                                    {"beta": 9.0, "weight": "cosine", "boundary": "none"}])
def test_structured_kernel_on_corotational_dem_and_wide_stencils(solver):
    model = build_model(parse_scene(block_scene(nx=14, ny=9, solver=solver,
                                                symmetry={"s": {"axis": "y", "at": 0.0}})))
    U = np.random.default_rng(2).standard_normal((model.particles.n, 3)) * 1e-3     # large rotations
    compare_one_call(model, U)


@pytest.mark.verification
@pytest.mark.parametrize("material", ["elastic", "elastoplastic"])
def test_structured_kernel_on_two_threads_equals_one_bit_for_bit(material):
    from studies.bench.kernels import block
    model = build_model(parse_scene(block(90 * 60, material)))
    model.use_kernel("structured")
    assert model.kernel == "structured" and model.groups[0].n >= model.parallel_min_bonds
    x = model.particles.x
    U = np.column_stack([1e-5 * np.sin(300.0 * x[:, 0]), 3e-3 * x[:, 1], 1e-5 * np.cos(200.0 * x[:, 1])])
    F1, F2 = np.zeros_like(U), np.zeros_like(U)
    e1 = model.internal_forces(U, F1)
    st1 = model.groups[0].st.copy()
    model.groups[0].st[...] = 0.0
    model.set_threads(2)
    try:
        e2 = model.internal_forces(U, F2)
    finally:
        model.set_threads(1)
    assert np.array_equal(F1, F2) and e1 == e2 and np.array_equal(st1, model.groups[0].st)


def test_a_scene_the_lattice_layout_cannot_express_falls_back_to_the_bond_list_and_says_why():
    # an L-shaped pair of bodies leaves empty sites in the bounding box
    scene = block_scene(nx=6, ny=4)
    scene["bodies"]["top"] = {"origin": [0.0, 0.04], "size": [0.03, 0.03], "spacing": 0.01, "thickness": 0.1,
                              "material": "m"}
    model = build_model(parse_scene(scene))
    assert model.kernel == "bond_list" and "bounding box" in model.kernel_reason
    assert model.choices["kernel"] == "bond_list" and model.choices["kernel_fallback_reason"] == model.kernel_reason
    with pytest.raises(ValueError, match="kernel"):
        model.use_kernel("fast")


@pytest.mark.slow
def test_benchmark_writes_every_figure_beside_its_target(tmp_path, monkeypatch):
    # tiny sizes: the table, the targets and the README come out of one run (the numbers mean nothing here);
    # the equal-accuracy runs are stand-ins (their fresh processes are `bench.t1_run`, tested by the bench itself)
    import pandas as pd

    from studies.bench import __main__ as bench
    from studies.bench import t1
    fake = lambda scene_file, method, spacing, element="quad2", extra=(): (0.034 + spacing / 100, 10 * spacing,
                                                                          9 * spacing, 10)
    monkeypatch.setattr(t1, "_fresh_t1_run", fake)
    reports = tmp_path / "reports"
    for study, (a, b) in (("beta", (30, 90)), ("performance", (999, 999))):   # the benchmark's own rows excepted
        (reports / study).mkdir(parents=True)
        (reports / study / "table.csv").write_text(f"N,wall time [s]\n1,{a}\n2,{b}\n")
    assert bench.main(["--sizes", "400", "--repeats", "1", "--big", "0", "--no-t1", "--quick", "--no-fem",
                       "--triad-size", "100000", "--out", str(tmp_path), "--reports", str(reports)]) == 0
    df = pd.read_csv(tmp_path / "table.csv")
    assert set(df["kernel"]) == {"structured", "bond_list"} and set(df["threads"]) == {1, 2}
    assert (df["bandwidth_fraction"] > 0).all() and (df["bytes_moved_per_bond"] > df["bytes_per_bond"]).all()
    el = df[(df["material"] == "elastic") & (df["threads"] == 1)].set_index("kernel")["bytes_per_bond"]
    assert el["structured"] < 16 < el["bond_list"]
    targets = pd.read_csv(tmp_path / "targets.csv")
    assert {"measured", "target", "met"} <= set(targets.columns) and len(targets) == 12      # no rooflines: --no-fem
    assert len(targets[targets["measure"].str.startswith("softening concrete kernel")]) == 2     # per kernel
    eq = targets[targets["measure"].str.startswith("T1 at equal accuracy")]
    assert len(eq) == 1 and eq["target"].tolist() == ["none"] and eq["met"].tolist() == ["no target"]     # retired
    sweep = targets[targets["measure"].str.startswith("full studies run all")]
    assert sweep["measured"].tolist() == [1.0] and sweep["particles"].tolist() == ["2 runs"]    # (30 + 90) s / 2
    ratio = pd.read_csv(tmp_path / "equal_accuracy_ratio.csv")
    assert set(ratio["pm_variant"]) == {"as printed", "corrected", "either"}
    readme = (tmp_path / "README.md").read_text()
    assert "Measured against target" in readme and f"{el['structured']:.1f}" in readme
    assert "T1 at equal accuracy" in readme and "model form" in readme and "**FEM / PM CPU time at equal accuracy" in readme
    assert not list(tmp_path.glob(".*"))                # no temporary file left behind
    written = (tmp_path / "targets.csv").read_text()
    (tmp_path / "README.md").unlink()
    (tmp_path / "targets.csv").unlink()
    assert bench.main(["--report-only", "--out", str(tmp_path)]) == 0          # rebuilt from the saved tables
    assert (tmp_path / "README.md").read_text() == readme and (tmp_path / "targets.csv").read_text() == written


@pytest.mark.verification
def test_the_benchmark_judges_the_generated_kernel_per_beta_and_the_timed_sweep():
    # the default (generated) kernel's series at beta = 1 and 4 each meet their own target: 3.5e8 and 4.5e8;
    # a sweep timed by --sweep is judged by its wall time, a failed one never meets the target
    import pandas as pd

    from studies.bench.report import targets_table
    rows = [{"kernel": "generated", "material": "elastic", "beta": b, "threads": 1, "particles": 99856,
             "bond_updates_per_s": r, "bond_updates_per_wall_s": r, "bytes_per_bond": float("nan"),
             "speedup_2_threads": float("nan")} for b, r in ((1.0, 4.0e8), (4.0, 4.0e8))]   # as beside kernel_rate's
    timed = {"exit_code": 0, "wall_min": 41.5, "cpu_min": 80.0, "jobs": 2, "code": "abc"}      # a --sweep row
    t = targets_table(pd.DataFrame(rows), None, None, timed=timed)
    rate = t[t["measure"].str.startswith("elastic kernel")]
    got = dict(zip(rate["measure"].str.extract(r"beta = (\d)")[0], zip(rate["target"], rate["met"])))
    assert got == {"1": (">= 3.5e+08", True), "4": (">= 4.5e+08", False)}
    sweep = t[t["measure"].str.contains("timed end to end")]
    assert sweep[["measured", "target", "met"]].values.tolist() == [[41.5, "<= 30", False]]
    recorded = {"runs": 2, "two_jobs_min": 20.0}             # the estimate from recorded run times: not judged then
    est = targets_table(pd.DataFrame(rows), None, None, sweep=recorded, timed=timed)
    assert est.loc[est["measure"].str.contains("an estimate"), ["target", "met"]].values.tolist() == [["none", "no target"]]
    alone = targets_table(pd.DataFrame(rows), None, None, sweep=recorded)
    assert alone.loc[alone["measure"].str.contains("an estimate"), "met"].tolist() == [True]
    failed = targets_table(pd.DataFrame(rows), None, None, timed={**timed, "exit_code": 1})
    assert not failed.loc[failed["measure"].str.contains("timed end to end"), "met"].item()
