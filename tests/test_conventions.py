"""Small conventions a newcomer meets first: tests import no `tests.*` package (plain `pytest` and
`python -m pytest` collect the same), a silent stage says so when it lasts, Dask in its own extra."""
from __future__ import annotations

import re
import time
import tomllib

from particle.core.slownote import SlowNote
from conftest import ROOT


def test_no_test_imports_the_tests_package():
    bad = [f"{p.name}:{n}" for p in sorted((ROOT / "tests").glob("*.py"))
           for n, line in enumerate(p.read_text().splitlines(), 1)
           if re.match(r"\s*(from tests[. ]|import tests\b)", line)]
    assert not bad, f"import conftest, not tests.conftest (plain pytest has no tests package): {bad}"


def test_pytest_sees_the_checkout_and_the_tests_folder_on_its_own():
    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert set(ini["pythonpath"]) == {".", "tests"} and ini["testpaths"] == ["tests"]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    readme = (ROOT / "README.md").read_text()
    assert re.search(r"^pytest \| tee", ci, re.M) and "python -m pytest" not in ci
    assert re.search(r"^pytest\s*$", readme, re.M)


def test_dask_is_its_own_extra_and_the_test_extra_still_has_it():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(d.startswith("dask[distributed]") for d in extras["cluster"])
    assert any(d.startswith("dask[distributed]") for d in extras["test"])      # tests/test_studies.py uses it
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert not any(d.startswith("dask") for d in deps)


def test_a_slow_stage_prints_its_note_and_its_time_a_quick_one_nothing(capsys):
    note = SlowNote("compiling ...", after=0.05).start()
    time.sleep(0.3)
    note.done()
    err = capsys.readouterr().err
    assert err.startswith("compiling ...\n") and "ready after" in err
    quick = SlowNote("compiling ...", after=5.0).start()
    quick.done()
    time.sleep(0.05)
    assert capsys.readouterr().err == ""
    off = SlowNote("compiling ...", after=0.01, enabled=False).start()
    time.sleep(0.1)
    off.done()
    assert capsys.readouterr().err == ""
