"""The FEM on the shared driver: a run killed by SIGTERM leaves an `interrupted` summary and its history;
resumed from its last checkpoint it ends with the history, frames and energies of an uninterrupted
run, bit for bit."""
import json
import signal
import subprocess
import sys
import time

import pytest

from particle.cli import main
from conftest import ROOT, T1

SETS = ["--solver", "fem", "--set", "bodies.beam.spacing=0.04", "--set", "solver.t_end=0.006",
        "--set", "output.history_every=7", "--set", "output.frames_every=500", "--set", "output.checkpoint_every=300"]


@pytest.mark.slow
@pytest.mark.verification
def test_fem_killed_by_sigterm_resumes_bit_for_bit(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", str(T1), "--out", str(ref), "--quiet", *SETS]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "particle.cli", "run", str(T1), "--out", str(cut), "--quiet", *SETS],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while not (cut / "checkpoint.npz").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    saved = json.loads((cut / "summary.json").read_text())
    assert proc.returncode == 1 and saved["status"] == "interrupted" and "signal" in saved["reason"]
    assert saved["steps_done"] < saved["steps"]                       # stopped in the middle
    assert (cut / "history.csv").read_bytes() != (ref / "history.csv").read_bytes()
    assert main(["run", str(T1), "--resume", str(cut), "--quiet", *SETS]) == 0
    assert (cut / "history.csv").read_bytes() == (ref / "history.csv").read_bytes()
    assert (cut / "frames.pvd").read_bytes() == (ref / "frames.pvd").read_bytes()
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ref, cut))
    assert a["status"] == b["status"] == "complete"
    assert a["energy"] == b["energy"] and a["probes"] == b["probes"] and a["steps_done"] == b["steps_done"]
