"""The study cache never keeps, nor serves, an interrupted run."""
from __future__ import annotations

import json

import numpy as np
import pytest

from studies.common import Case, Serial, run_cases

CASE = Case("t1_short", "steel_beam_elastic.toml", ("solver.t_end=1e-4", "output.frames_every=0"))


class Interrupted:
    """An executor whose runs all end interrupted (as after SIGTERM)."""
    label = "fake"

    def map(self, tasks):
        for i, _ in enumerate(tasks):
            yield i, {"t": np.zeros(1), "columns": {}, "units": {}, "summary": {"status": "interrupted"}}


@pytest.mark.verification
def test_an_interrupted_run_is_not_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    with pytest.raises(SystemExit, match="interrupted, not cached"):
        run_cases("x", [CASE], Interrupted(), progress=False, log=lambda s: None)
    assert not list(tmp_path.rglob("case.json"))


@pytest.mark.verification
def test_an_interrupted_cache_entry_is_run_again(tmp_path, monkeypatch):
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    first = run_cases("x", [CASE], Serial(), progress=False, log=lambda s: None)["t1_short"]
    summary = tmp_path / "cache" / first.key / "summary.json"
    s = json.loads(summary.read_text())
    summary.write_text(json.dumps({**s, "status": "interrupted"}))
    lines = []
    again = run_cases("x", [CASE], Serial(), progress=False, log=lines.append)["t1_short"]
    assert again.summary["status"] == "complete" and "cached" not in lines[0]


@pytest.mark.verification
def test_a_report_accepts_the_runs_of_a_named_older_code_version_only(tmp_path, monkeypatch):
    import shutil
    from studies.common import CacheOnly, run_versions
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    first = run_cases("x", [CASE], Serial(), progress=False, log=lambda s: None)["t1_short"]
    digest, version = first.key.rsplit("-", 1)
    shutil.move(tmp_path / "cache" / first.key, tmp_path / "cache" / f"{digest}-0ld0ld0ld0ld")   # as if run earlier
    assert run_cases("x", [CASE], CacheOnly(), progress=False, log=lambda s: None)["t1_short"] is None
    got = run_cases("x", [CASE], CacheOnly(["0ld0ld0ld0ld"]), progress=False, log=lambda s: None)["t1_short"]
    assert got is not None and got.key == f"{digest}-0ld0ld0ld0ld"
    assert run_versions({"a": got}) == "code version 0ld0ld0ld0ld (hash of particle/ and reference_fem/)"
