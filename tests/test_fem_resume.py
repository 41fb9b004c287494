"""The FEM on the shared driver: a run killed by SIGTERM leaves an `interrupted` summary and its history;
resumed from its last checkpoint it ends with the history, frames and energies of an uninterrupted
run, bit for bit."""
import json
import signal
import subprocess
import sys
import time

import pytest

from particle.core.cli import main
from conftest import ROOT, T1

SETS = ["--solver", "fem", "--set", "bodies.beam.spacing=0.04", "--set", "solver.t_end=0.006",
        "--set", "output.history_every=7", "--set", "output.frames_every=500", "--set", "output.checkpoint_every=300"]


@pytest.mark.slow
@pytest.mark.verification
def test_fem_killed_by_sigterm_resumes_bit_for_bit(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert main(["run", str(T1), "--out", str(ref), "--quiet", *SETS]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "particle.core.cli", "run", str(T1), "--out", str(cut), "--quiet", *SETS],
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


@pytest.mark.verification
@pytest.mark.parametrize("law", ["elastoplastic", "concrete"])
def test_fem_resume_restores_the_material_state(tmp_path, law):
    """Resumed from a checkpoint after yielding (J2) or cracking (crack-band damage) and unloading, the
    FEM ends where the uninterrupted run ends, bit for bit (without the material state it does not:
    checked by hand for both laws with the material arrays left out of `FemStepper.restore`)."""
    from test_capabilities import base_scene, chain, concrete, setter

    from particle.core.run import simulate
    from particle.core.scene import parse_scene
    raw = base_scene("fem")
    chain(concrete(tensile_strength=4e6) if law == "concrete" else setter("materials.m.yield_stress", 2e7),
          setter("output.checkpoint_every", 7), setter("solver.t_end", 4e-5),
          setter("loads.p.history", {"kind": "triangle", "peak_time": 1e-5, "end_time": 2e-5}),   # unloads
          setter("probes.d", {"kind": "energy", "component": "dissipated"}))(raw)
    sc = parse_scene(raw)
    full = simulate(sc, tmp_path / "full", progress=False)
    simulate(sc, tmp_path / "cut", progress=False)
    again = simulate(sc, tmp_path / "cut", progress=False, resume=True)      # from the last checkpoint
    assert full.columns["d"][-1] > 0 and full.summary["steps"] % 7 != 0
    assert (tmp_path / "cut" / "history.csv").read_bytes() == (tmp_path / "full" / "history.csv").read_bytes()
    assert again.summary["energy"] == full.summary["energy"]
