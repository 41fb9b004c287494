"""Interrupt handling shared by every solver.

`interruptible()`: during the time loop SIGINT and SIGTERM only set a flag that the driver polls, so a
run can flush its history and mark its summary `interrupted`. `setup_signals()`: during set-up SIGTERM
acts like SIGINT (KeyboardInterrupt), so the front door (`particle.run.simulate`) can mark the summary.
Both do nothing off the main thread (signals are delivered to the main thread only).
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def interruptible() -> Iterator[dict]:
    """Yield {"stop": False}; SIGINT / SIGTERM set "stop" to True until the context ends."""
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
