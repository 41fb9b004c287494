"""Report helpers (studies/engine/report.py)."""
from __future__ import annotations

import numpy as np
import pytest

from studies.engine.report import thin


@pytest.mark.verification
def test_thinning_a_long_curve_keeps_its_ends_and_every_bucket_extreme_in_order():
    t = np.linspace(0.0, 0.04, 60_001)
    y = np.sin(2 * np.pi * 45.0 * t) + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
    y[12_345] = 5.0                                     # a one-sample spike
    tt, yy = thin(t, y, buckets=500)
    assert len(tt) <= 2 * 500 + 2 and np.all(np.diff(tt) > 0)
    assert (tt[0], tt[-1]) == (t[0], t[-1])
    assert yy.max() == y.max() == 5.0 and yy.min() == y.min()
    assert set(zip(tt, yy)) <= set(zip(t, y))            # samples of the curve, none made up
    tt, yy = thin(t[:60_000], y[:60_000], buckets=500)   # buckets of equal size, no shorter last one
    assert len(tt) <= 2 * 500 + 2 and yy.max() == 5.0
    short = t[:900], y[:900]
    assert thin(*short, buckets=500)[0] is short[0]       # short curves as they are


@pytest.mark.verification
def test_report_files_are_written_atomically(tmp_path, monkeypatch):
    # an interruption between writing a file and renaming it into place (os.replace failing for that
    # file) must leave the old file whole, file by file: a direct write would have overwritten it
    import os
    from pathlib import Path

    import matplotlib.pyplot as plt
    import pandas as pd

    from particle.core import output
    from studies.engine import report

    study = tmp_path / "s"

    def write_all(new: bool):
        report.write_table(pd.DataFrame({"a": [2.0, 3.0] if new else [1.0]}), study, "t")
        report.write_readme(study, "s", "title", "new" if new else "old", quick=not new, tables=("t",))
        report.save(plt.figure(figsize=(2, 2) if new else (3, 3)), study / "f.png")
        report.write_contradictions(study, [("claim", "new" if new else "old", "why")])
        report.write_index(tmp_path, ["s"])
    write_all(False)
    old = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert {str(p) for p in old} == {"s/t.csv", "s/t.md", "s/README.md", "s/headline.json", "s/f.png",
                                     "s/contradictions.json", "README.md"}
    real = os.replace
    for name in old:
        for p, data in old.items():                     # every file back to its old content
            (tmp_path / p).write_bytes(data)

        def interrupted(src, dst, name=name):
            if Path(dst) == tmp_path / name:
                raise KeyboardInterrupt
            real(src, dst)
        monkeypatch.setattr(output.os, "replace", interrupted)
        with pytest.raises(KeyboardInterrupt):
            write_all(True)
        monkeypatch.undo()
        assert (tmp_path / name).read_bytes() == old[name], name
        assert not list(tmp_path.rglob(".*")), "a temporary file was left behind"
