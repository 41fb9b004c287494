"""Studies: a --quick run of the cheap studies into a temporary reports folder, and the Dask executor."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from studies import beam
from studies.__main__ import main
from studies.common import CacheOnly, Serial, run_cases
from studies.convergence import gci
from studies.accuracy_cost import pareto
from studies.report import fmt

pytestmark = pytest.mark.slow
CHEAP = ("boundary", "convergence", "beta", "weight_shape")


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Reports of the cheap studies (quick sweep); runs come from the shared cache (runs/cache) or are run."""
    root = tmp_path_factory.mktemp("reports")
    mp = pytest.MonkeyPatch()
    mp.setenv("STUDIES_REPORTS", str(root))
    assert main(["run", *CHEAP, "--quick", "--quiet"]) == 0
    yield root
    mp.undo()


def table(reports, study, name="table"):
    return pd.read_csv(reports / study / f"{name}.csv")


@pytest.mark.parametrize("study", CHEAP)
def test_tables_figures_and_readme_are_written(reports, study):
    out = reports / study
    for f in ("table.csv", "table.md", "README.md", "headline.json"):
        assert (out / f).is_file(), f
    assert list(out.glob("*.png"))
    assert json.loads((out / "headline.json").read_text())["status"] == "done"
    assert study in (reports / "README.md").read_text()


@pytest.mark.parametrize("study, name, rows", [("boundary", "table", 4), ("beta", "table", 12),
                                               ("weight_shape", "table", 8), ("convergence", "gci", 2)])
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
    row = table(reports, "beta").set_index(["N", "beta", "treatment"]).loc[(800, 1, "on")]
    assert abs(row["peak err vs Timoshenko [%]"]) < 1.5
    assert abs(row["period err vs Timoshenko [%]"]) < 1.5


def test_headline_treatment_brings_the_result_closer_to_the_series(reports):
    d = table(reports, "boundary").set_index(["N", "treatment"])
    for n in (200, 800):
        for q in ("peak", "period"):
            col = f"{q} err vs Timoshenko [%]"
            assert abs(d.loc[(n, "on"), col]) < abs(d.loc[(n, "off"), col])


def test_gci_recovers_order_and_limit_of_a_known_sequence():
    h = [4.0, 2.0, 1.0]
    g = gci(h, [1 + 0.01 * x ** 2 for x in h], ref=1.0)
    assert g["observed order p"] == pytest.approx(2.0)
    assert g["Richardson f_ext"] == pytest.approx(1.0)
    assert g["GCI fine [%]"] == pytest.approx(100 * 1.25 * (0.03 / 1.01) / 3)
    assert not g["oscillatory"]


def test_pareto_front():
    cost, err = np.array([1.0, 2.0, 3.0, 4.0]), np.array([5.0, 6.0, 1.0, 1.0])
    assert pareto(cost, err).tolist() == [True, False, True, False]


def test_dask_cluster_gives_the_serial_results(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from studies.common import DaskScheduler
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
