"""Studies: a --quick run of every study into a temporary reports folder, headline checks, and the
Dask executor."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from studies.__main__ import discover, main
from studies.accuracy_cost import pareto
from studies.engine import steel_beam as beam
from studies.engine.executors import CacheOnly, Serial
from studies.engine.report import fmt
from studies.engine.sweep import run_cases

pytestmark = pytest.mark.slow
STUDIES = discover()[1]


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Reports of every study (quick sweep); runs come from the shared cache (runs/cache) or are run."""
    root = tmp_path_factory.mktemp("reports")
    mp = pytest.MonkeyPatch()
    mp.setenv("STUDIES_REPORTS", str(root))
    assert main(["run", *STUDIES, "--quick", "--quiet", "--jobs", "2"]) == 0      # the README's first command
    yield root
    mp.undo()


def table(reports, study, name="table"):
    return pd.read_csv(reports / study / f"{name}.csv")


@pytest.mark.parametrize("study", STUDIES)
def test_tables_figures_and_readme_are_written(reports, study):
    out = reports / study
    for f in ("README.md", "headline.json"):
        assert (out / f).is_file(), f
    tables = list(out.glob("*.csv"))
    assert tables, "no CSV table"
    for t in tables:
        assert t.with_suffix(".md").is_file(), f"{t.name} has no Markdown twin"
    assert list(out.glob("*.png"))
    assert json.loads((out / "headline.json").read_text())["status"] == "done"
    assert study in (reports / "README.md").read_text()


@pytest.mark.parametrize("study, name, rows", [("boundary", "table", 4), ("beta", "table", 12),
                                               ("weight_shape", "table", 8), ("convergence", "table", 6),
                                               ("mesh_dependence", "table", 12), ("mesh_dependence", "spread", 6),
                                               ("accuracy_cost", "table", 8)])
def test_every_table_number_came_from_a_run(reports, study, name, rows):
    df = table(reports, study, name)
    assert len(df) >= rows
    num = df.select_dtypes("number").to_numpy(float)
    assert np.isfinite(num).all(), f"{study}/{name}.csv holds NaN or inf"


def test_table_matches_the_cached_runs(reports):
    from studies import boundary
    res = run_cases("boundary", boundary.cases(True), CacheOnly(), log=lambda s: None)
    df = table(reports, "boundary")
    for r, (_, row) in zip(res.values(), df.iterrows()):
        m = beam.measure(*beam.deflection(r))
        assert row["peak [mm]"] == pytest.approx(1e3 * m.peak, rel=1e-12)
        assert row["steps"] == r.summary["steps"]


def test_readme_numbers_are_generated_from_the_table(reports):
    off = table(reports, "boundary").set_index(["N", "treatment"]).loc[(200, "off")]
    assert f"{fmt(off['peak [mm]'])} mm" in (reports / "boundary" / "README.md").read_text()


def test_headline_800_particles_beta1_within_1p5_percent_of_timoshenko(reports):
    # same tolerance as tests/test_t1_elastic.py
    row = table(reports, "beta").set_index(["variant", "N", "beta", "treatment"]).loc[("as printed", 800, 1, "on")]
    assert abs(row["peak err vs Timoshenko [%]"]) < 1.5
    assert abs(row["period err vs Timoshenko [%]"]) < 1.5


def test_headline_treatment_brings_the_result_closer_to_the_series(reports):
    d = table(reports, "boundary").set_index(["N", "treatment"])
    for n in (200, 800):
        for q in ("peak", "period"):
            col = f"{q} err vs Timoshenko [%]"
            assert abs(d.loc[(n, "on"), col]) < abs(d.loc[(n, "off"), col])


def test_headline_mesh_dependence(reports):
    # same criteria as tests/test_tension.py: DEM peak = 0.9 ft x section = 1.8 kN within 3 %; the DEM
    # dissipation grows with the particle size; the crack band's does not (10 %)
    df = table(reports, "mesh_dependence")
    dem = df[df["method"] == "DEM"]
    assert np.all(np.abs(dem["peak force [kN]"] / 1.8 - 1) < 0.03)
    assert dem.sort_values("N")["dissipated [J]"].is_monotonic_decreasing
    spread = table(reports, "mesh_dependence", "spread").set_index("method")
    assert spread.loc["DEM crack band", "dissipated spread [%]"] < 10


def test_headline_rc_beam(reports):
    # every RC run balances its energy within 2 % (tests/test_rc_beam.py); the paper comparison is filled
    df = table(reports, "rc_beam")
    assert np.all(df["energy error [%]"] < 2.0)
    paper = table(reports, "rc_beam", "paper_comparison")
    assert np.isfinite(paper["paper (approx.)"]).all() and paper["ours"].notna().sum() >= 6


def test_pareto_front():
    cost, err = np.array([1.0, 2.0, 3.0, 4.0]), np.array([5.0, 6.0, 1.0, 1.0])
    assert pareto(cost, err).tolist() == [True, False, True, False]


def test_dask_cluster_gives_the_serial_results(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from studies.engine.executors import DaskScheduler
    cases = [beam.pm_case(200, b) for b in (1, 4)]
    cases = [type(c)(c.name, c.scene, c.overrides + ("solver.t_end=0.005",), c.meta) for c in cases]
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path / "serial"))
    serial = run_cases("dask_check", cases, Serial(), progress=False)
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path / "dask"))
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        remote = run_cases("dask_check", cases, DaskScheduler(cluster.scheduler_address), progress=False)
    for name in serial:
        a, b = serial[name], remote[name]
        assert a.key == b.key
        pd.testing.assert_frame_equal(a.history, b.history, check_exact=True)
        assert a.summary["steps"] == b.summary["steps"] and math.isclose(a.summary["dt"], b.summary["dt"])
