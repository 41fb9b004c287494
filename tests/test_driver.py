"""The shared driver (`particle.core.driver`) on a stepper that is no solver of the suite: an undamped
oscillator advanced by the leapfrog. Records, abort, interrupt and checkpoint/resume are the
driver's, whatever the stepper."""
import json
import os
import signal

import numpy as np
import pytest

from particle.core.driver import Unstable, drive
from particle.core.scene import load_scene
from conftest import T1


class Oscillator:
    """x'' = -x, leapfrog; optionally raises Unstable or sends itself SIGTERM at a given step."""

    def __init__(self, dt=0.01, fail_at=None, signal_at=None):
        self.n, self.dt = 0, dt
        self.x, self.v = np.array([1.0]), np.array([0.0])
        self.fail_at, self.signal_at = fail_at, signal_at

    def step(self, record):
        if self.n == self.fail_at:
            raise Unstable(f"unstable at step {self.n}")
        if self.n == self.signal_at:
            os.kill(os.getpid(), signal.SIGTERM)
        state = (self.x.copy(), self.v.copy()) if record else None
        self.v -= self.dt * self.x
        self.x += self.dt * self.v
        self.n += 1
        return state

    def steps(self, n):
        for _ in range(n):
            self.step(False)

    def checkpoint(self):
        return {"x": self.x, "v": self.v}, {"n": self.n}

    def restore(self, arrays, meta):
        self.x[...], self.v[...], self.n = arrays["x"], arrays["v"], meta["n"]


def scene(*sets):
    return load_scene(T1, ["output.history_every=3", "output.frames_every=0", *sets])


def sample(state):
    return np.concatenate(state)


def test_records_every_kth_step_and_the_last():
    run = drive(Oscillator(), 20, scene(), None, sample, 2, progress=False)
    assert run.status == "complete" and run.steps_done == 21
    assert np.allclose(run.t, 0.01 * np.array([0, 3, 6, 9, 12, 15, 18, 20]), rtol=0, atol=1e-15)
    assert run.samples.shape == (8, 2) and run.samples[0, 0] == 1.0


def test_an_unstable_step_aborts_with_its_reason_and_keeps_the_records():
    run = drive(Oscillator(fail_at=7), 20, scene(), None, sample, 2, progress=False)
    assert run.status == "aborted" and run.reason == "unstable at step 7" and len(run.t) == 3     # steps 0, 3, 6


def test_sigterm_interrupts_and_the_handler_is_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    run = drive(Oscillator(signal_at=10), 20, scene(), tmp_path, sample, 2, progress=False)
    assert run.status == "interrupted" and "signal" in run.reason and run.steps_done < 21
    assert signal.getsignal(signal.SIGTERM) is before
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "running"   # the solver writes the end


def test_resume_from_a_checkpoint_equals_the_uninterrupted_run(tmp_path):
    sc = scene("output.checkpoint_every=5")
    for d in ("full", "cut"):
        (tmp_path / d).mkdir()
    full = drive(Oscillator(), 23, sc, tmp_path / "full", sample, 2, progress=False)
    cut = drive(Oscillator(fail_at=13), 23, sc, tmp_path / "cut", sample, 2, progress=False)
    assert cut.status == "aborted"                              # last checkpoint: step 10
    again = drive(Oscillator(), 23, sc, tmp_path / "cut", sample, 2, resume=True, progress=False)
    assert again.status == "complete" and np.array_equal(again.t, full.t)
    assert np.array_equal(again.samples, full.samples)


def test_a_checkpoint_of_another_scene_is_refused_by_name(tmp_path):
    from particle.core.scene import SceneError
    drive(Oscillator(), 10, scene("output.checkpoint_every=5"), tmp_path, sample, 2, progress=False)
    with pytest.raises(SceneError, match="different scene") as err:
        drive(Oscillator(), 10, scene("output.checkpoint_every=5", "solver.beta=4"), tmp_path, sample, 2,
              resume=True, progress=False)
    assert err.value.field == "--resume"
