"""The output folder of a run: checked before set-up, held by an exclusive lock, cleared of a previous
run's files.

`claim(out, resume)` refuses a folder that cannot hold the outputs (an existing file, a name the file
system refuses, no write permission) or that another live run holds, before any set-up. The lock is
`DIR/.lock`, held with flock(2) for the life of the run, so the kernel releases it when the holder
dies however it dies; the file records the holder (pid, host, start time). A lock file that names a
holder but is not held is stale (a killed run): it is reported and taken over. A new run (not
`resume`) then marks the folder `running` in summary.json (replacing a previous run's summary
atomically) and removes that run's history, frames and checkpoint, so no file of an earlier run can
be mistaken for one of this run.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import socket
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .output import write_summary
from .scene.schema import SceneError

LOCK = ".lock"
# files of a previous run (and frames/)
PREVIOUS = ("history.csv", "history.units.json", "frames.pvd", "checkpoint.npz")


def _os_reason(exc: OSError) -> str:
    return {errno.ENAMETOOLONG: "the name is too long for the file system",
            errno.EACCES: "permission denied", errno.EPERM: "permission denied",
            errno.EROFS: "the file system is read-only", errno.ENOSPC: "no space left on the device",
            errno.ENOTDIR: "a part of the path is a file, not a folder"}.get(exc.errno, exc.strerror or str(exc))


def check_out(out: str | Path, resume: bool, field: str = "--out") -> Path:
    """The folder as a Path, created unless `resume`; refuse it by name if it cannot hold a run."""
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise SceneError(field, str(out), "is an existing file, not a folder")
        if resume and not out.is_dir():
            raise SceneError(field, str(out), "does not exist: --resume needs the folder of an earlier run")
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SceneError(field, str(out), f"cannot be created: {_os_reason(exc)}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise SceneError(field, str(out), "is not writable")
    return out


def _holder(text: str) -> dict:
    try:
        info = json.loads(text)
        return info if isinstance(info, dict) else {}
    except ValueError:
        return {}


def _describe(h: dict) -> str:
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(h["start"])) if "start" in h else "?"
    return f"pid {h.get('pid', '?')} on host {h.get('host', '?')} (since {since})"


@contextmanager
def claim(out: str | Path, resume: bool = False, field: str = "--out") -> Iterator[Path]:
    """Check the folder, hold its lock for the block, and (new run) clear the previous run's files."""
    out = check_out(out, resume, field)
    path = out / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise SceneError(field, str(out), f"cannot hold a lock file: {_os_reason(exc)}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held = _holder(os.pread(fd, 4096, 0).decode(errors="replace"))
            raise SceneError(field, str(out), f"is in use by another run: {_describe(held)}; "
                             "wait for it, or choose another folder") from None
        old = _holder(os.pread(fd, 4096, 0).decode(errors="replace"))
        if old:
            print(f"warning: {out}: stale lock of a run that ended without releasing it ({_describe(old)}); "
                  "taking it over", file=sys.stderr)
        me = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "start": time.time()}).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, me, 0)
        if not resume:
            _clear(out)
        try:
            yield out
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)                    # closing the descriptor releases the flock


def _clear(out: Path) -> None:
    """Mark the folder `running` (atomic replace of any earlier summary), then remove the earlier
    run's other files."""
    write_summary(out / "summary.json", {"status": "running", "reason": "set-up: the run has not started"})
    for name in PREVIOUS:
        (out / name).unlink(missing_ok=True)
    if (out / "frames").is_dir():
        shutil.rmtree(out / "frames")
