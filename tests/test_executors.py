"""studies.common executors: the process pool returns every task's result (or its exception) by index and keeps
its workers across studies; it starts afresh after a worker dies."""
from __future__ import annotations

import math
import os

import pytest

from studies.common import Pool, Serial

pytestmark = [pytest.mark.verification, pytest.mark.slow]


def _pid(_):
    return os.getpid()


def _fail(_):
    raise ValueError("bad case")


def _die(_):
    os._exit(1)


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


def test_serial_matches_the_pool():
    tasks = [("a", math.sqrt, (float(k),)) for k in range(4)]
    assert dict(Serial().map(tasks)) == {k: math.sqrt(k) for k in range(4)}
