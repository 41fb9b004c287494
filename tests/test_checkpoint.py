"""Nothing lost: checkpoints, resume bit for bit after kill -9, no half-written files."""
import subprocess
import sys
import time

import pytest

from particle.core.cli import main
from conftest import T1

SETS = ["--set", "output.checkpoint_every=400", "--set", "output.history_every=7", "--set", "solver.t_end=0.04"]


def run_cli(out, *extra):
    assert main(["run", str(T1), "--out", str(out), "--quiet", *SETS, *extra]) == 0


def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    run_cli(ref)
    proc = subprocess.Popen([sys.executable, "-m", "particle.core.cli", "run", str(T1), "--out", str(cut), "--quiet", *SETS])
    deadline = time.time() + 120
    while not (cut / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(0.2)
    proc.kill()                                           # SIGKILL: no handler runs, nothing is flushed
    proc.wait()
    assert (cut / "checkpoint.npz").exists()
    summary = (cut / "summary.json").read_text()
    if '"complete"' in summary:
        pytest.skip("the run finished before it could be killed")
    assert '"running"' in summary                         # an unfinished run never looks complete
    (cut / ".checkpoint.npz.99999.tmp").write_bytes(b"half a checkpoint")   # a write cut short
    assert main(["run", str(T1), "--resume", str(cut), "--quiet", *SETS]) == 0
    assert (cut / "history.csv").read_bytes() == (ref / "history.csv").read_bytes()


def test_resume_refuses_another_scene(tmp_path, capsys):
    run_cli(tmp_path)
    assert main(["run", str(T1), "--resume", str(tmp_path), "--quiet", *SETS, "--set", "solver.beta=4"]) == 2
    assert "different scene" in capsys.readouterr().err
