"""A line on stderr when a silent stage outlasts a few seconds (numba compiling kernels on a fresh
machine), and how long it took once it ends."""
from __future__ import annotations

import sys
import threading
import time


class SlowNote:
    """`start()`; if `done()` has not come `after` seconds later, print `message`; `done()` then prints
    how long the stage took. Disabled: neither."""

    def __init__(self, message: str, after: float = 3.0, enabled: bool = True):
        self.message, self.after, self.enabled = message, after, enabled
        self.fired, self.t0, self.timer = False, 0.0, None

    def _fire(self) -> None:
        self.fired = True
        print(self.message, file=sys.stderr, flush=True)

    def start(self) -> "SlowNote":
        self.t0 = time.perf_counter()
        if self.enabled:
            self.timer = threading.Timer(self.after, self._fire)
            self.timer.daemon = True
            self.timer.start()
        return self

    def done(self) -> None:
        if self.timer is None:
            return
        self.timer.cancel()
        self.timer = None
        if self.fired:
            print(f"  ... ready after {time.perf_counter() - self.t0:.0f} s", file=sys.stderr, flush=True)
