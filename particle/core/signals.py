"""Interrupt handling shared by every solver.

`interruptible()`: during the time loop SIGINT and SIGTERM only set a flag that the driver polls, so a
run can flush its history and mark its summary `interrupted`. `setup_signals()`: during set-up SIGTERM
acts like SIGINT (KeyboardInterrupt), so the front door (`particle.core.run.simulate`) can mark the summary.
Both do nothing off the main thread (signals are delivered to the main thread only).
`remembered_interrupts()` (the command line, from its start): a SIGINT before the time loop is also
remembered, so that one swallowed by a library during an import or set-up (a bare `except:`) is
raised again when the time loop would start.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

PENDING = {"sigint": False}       # a SIGINT arrived under `remembered_interrupts`


@contextmanager
def remembered_interrupts() -> Iterator[None]:
    """Until the context ends, SIGINT raises KeyboardInterrupt, as by default, and is remembered
    (`PENDING`) for `interruptible`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        PENDING["sigint"] = True
        raise KeyboardInterrupt
    PENDING["sigint"] = False
    old = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        PENDING["sigint"] = False


@contextmanager
def interruptible() -> Iterator[dict]:
    """Yield {"stop": False}; SIGINT / SIGTERM set "stop" to True until the context ends. A remembered
    SIGINT (`remembered_interrupts`) raises KeyboardInterrupt on entry: the time loop does not start."""
    if PENDING["sigint"]:
        raise KeyboardInterrupt
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def handler(signum, frame):
        flag["stop"] = True
    for s in old:
        signal.signal(s, handler)
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextmanager
def setup_signals() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt until the context ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
