"""studies.common executors: the process pool returns every task's result (or its exception) by index and keeps
its workers across studies; it starts afresh after a worker dies."""
from __future__ import annotations

import math
import os

import pytest

from studies.engine.executors import Pool, Serial

pytestmark = [pytest.mark.verification, pytest.mark.slow]


def _pid(_):
    return os.getpid()


def _fail(_):
    raise ValueError("bad case")


def _die(_):
    os._exit(1)


def _bad_scene(_):
    from particle.core.scene.schema import SceneError
    raise SceneError("materials.concrete.softening_modulus", 1e8, "give exactly one of softening_modulus or "
                     "fracture_energy")


def test_pool_maps_by_index_and_reuses_its_workers():
    pool = Pool(2)
    try:
        tasks = [("a", math.sqrt, (float(k),)) for k in range(6)] + [("b", _fail, (0,))]
        out = dict(pool.map(tasks))
        assert [out[k] for k in range(6)] == [math.sqrt(k) for k in range(6)]
        assert isinstance(out[6], ValueError)
        first = set(dict(pool.map([("p", _pid, (k,)) for k in range(8)])).values())
        again = set(dict(pool.map([("p", _pid, (k,)) for k in range(8)])).values())
        assert again <= first and os.getpid() not in first            # the same worker processes, not this one
    finally:
        pool.close()


def test_pool_starts_afresh_after_a_worker_dies():
    pool = Pool(1)
    try:
        dead = dict(pool.map([("d", _die, (0,))]))
        assert isinstance(dead[0], Exception)
        assert dict(pool.map([("a", math.sqrt, (4.0,))])) == {0: 2.0}
    finally:
        pool.close()


def test_a_scene_error_in_a_worker_comes_back_whole_and_the_pool_lives_on():
    # a SceneError that pickled by its message alone did not unpickle in the parent: the pool broke
    # ("terminated abruptly") and every pending case failed with it
    pool = Pool(1)
    try:
        out = dict(pool.map([("s", _bad_scene, (0,)), ("a", math.sqrt, (9.0,))]))
        assert type(out[0]).__name__ == "SceneError" and out[0].field == "materials.concrete.softening_modulus"
        assert "fracture_energy" in str(out[0]) and out[1] == 3.0
    finally:
        pool.close()


def test_an_isolated_pool_runs_every_task_in_a_fresh_process_jobs_at_once():
    for jobs in (1, 2):
        pool = Pool(jobs, isolated=True)
        out = dict(pool.map([("p", _pid, (k,)) for k in range(4)]))
        assert sorted(out) == [0, 1, 2, 3] and len(set(out.values())) == 4 and os.getpid() not in out.values()
        assert pool.at_once == jobs and ("serial" in pool.label) == (jobs == 1)


def test_serial_matches_the_pool():
    tasks = [("a", math.sqrt, (float(k),)) for k in range(4)]
    assert dict(Serial().map(tasks)) == {k: math.sqrt(k) for k in range(4)}
