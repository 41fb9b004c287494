"""The benchmark's clocks: wall time beside CPU time (process time: every thread of the process; for a
child process its user + system time), the load average, and medians over interleaved repeats.

On a shared machine wall time includes the time other processes held the cores; CPU time counts only
this process's own work (it still grows somewhat under load: shared caches and memory bandwidth), so
the benchmark's rates are stated in CPU time and its wall times beside them.
"""
from __future__ import annotations

import os
import resource
import subprocess
import time
from pathlib import Path
from typing import Callable

import numpy as np

REPEATS = 5             # the fewest interleaved repeats behind any median the benchmark reports


def load_average() -> list[str]:
    """The 1, 5 and 15 min load averages (/proc/loadavg; "?" where there is none)."""
    f = Path("/proc/loadavg")
    return f.read_text().split()[:3] if f.exists() else ["?"] * 3


def machine_state(loads: list[list[str]]) -> str:
    """'quiet' or 'loaded', with the reason: loaded when any recorded 1-min load average exceeds the core
    count (more runnable threads than cores; the benchmark's own one or two threads count in it)."""
    ones = [float(x[0]) for x in loads if x and x[0] != "?"]
    if not ones:
        return "of unknown load (no /proc/loadavg)"
    cores = os.cpu_count() or 1
    state = "loaded" if max(ones) > cores else "quiet"
    return f"{state} (largest 1-min load average {max(ones):.2f} on {cores} cores, this run's own threads included)"


def clocks() -> tuple[float, float]:
    """(wall, process CPU) now [s]."""
    return time.perf_counter(), time.process_time()


def since(start: tuple[float, float]) -> tuple[float, float]:
    """(wall, CPU) seconds since `start` (from `clocks`)."""
    wall, cpu = clocks()
    return wall - start[0], cpu - start[1]


def children_cpu() -> float:
    """User + system time of the waited-for child processes so far [s]."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_child(cmd: list[str], **kwargs) -> tuple[subprocess.CompletedProcess, float, float]:
    """(completed process, wall, CPU [s]) of one child process run to its end (subprocess.run, check=True)."""
    c0, t0 = children_cpu(), time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, check=True, **kwargs)
    return r, time.perf_counter() - t0, children_cpu() - c0


def interleaved(cases: dict, fn: Callable, repeats: int = REPEATS) -> dict:
    """{case: [fn(*case) of each round]}: `repeats` rounds, each calling fn once per case in turn, so that
    a drift of the machine's load reaches every case alike."""
    out = {k: [] for k in cases}
    for _ in range(repeats):
        for k, args in cases.items():
            out[k].append(fn(*args))
    return out


def median(values) -> float:
    return float(np.median(np.asarray(values, float)))
