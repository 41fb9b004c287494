"""The output folder of a run: checked before set-up, held by an exclusive lock, and touched only after
the set-up has passed, only in the run's own files.

`claim(out, resume)` refuses a folder that cannot hold the outputs (an empty name, an existing file,
a name the file system refuses, no write permission, a `frames` entry that is not a plain folder), a
non-empty folder that carries no run marker (`.particle-run.json`: someone else's data), or one that
another live run holds, before any set-up. The lock is `DIR/.lock`, created exclusively without
following a link (O_CREAT | O_EXCL | O_NOFOLLOW), held with flock(2) for the life of the run (the
kernel releases it however the holder dies) and removed at the end; it records the holder (pid, host,
start time). A lock file left by a killed run is stale: it is reported and taken over.

Nothing else is written until the solver's set-up has passed: `begin` (called by the driver before
the first step) writes the marker (scene digest, and the identity of every file an earlier run left)
and a `running` summary; files are then replaced (atomic renames), never deleted first; `retire`,
after the new history and summary are written, removes what the earlier run left and this one did not
replace (its surplus frames, a checkpoint). A run that ends on an error is marked `failed` (`fail`).
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .output import atomic_write_text, write_summary
from .scene.schema import SceneError

LOCK = ".lock"
MARKER = ".particle-run.json"
PREVIOUS = ("history.csv", "history.units.json", "frames.pvd", "checkpoint.npz")   # files of a run (and frames/frame_*.vtu)


def _os_reason(exc: OSError) -> str:
    return {errno.ENAMETOOLONG: "the name is too long for the file system",
            errno.EACCES: "permission denied", errno.EPERM: "permission denied",
            errno.EROFS: "the file system is read-only", errno.ENOSPC: "no space left on the device",
            errno.ENOTDIR: "a part of the path is a file, not a folder",
            errno.ELOOP: "it is a symbolic link"}.get(exc.errno, exc.strerror or str(exc))


def check_out(out: str | Path, resume: bool, field: str = "--out") -> Path:
    """The folder as a Path, created unless `resume`; refuse it by name if it cannot hold a run or holds
    files that are not a run's (see the module doc)."""
    if not str(out).strip():
        raise SceneError(field, str(out), "is empty: name the output folder (use '.' for the current one)")
    out = Path(out)
    try:
        if out.exists() and not out.is_dir():
            raise SceneError(field, str(out), "is an existing file, not a folder")
        if resume and not out.is_dir():
            raise SceneError(field, str(out), "does not exist: --resume needs the folder of an earlier run")
        out.mkdir(parents=True, exist_ok=True)
        entries = {p.name for p in out.iterdir()} - {LOCK}
    except OSError as exc:
        raise SceneError(field, str(out), f"cannot be created: {_os_reason(exc)}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise SceneError(field, str(out), "is not writable")
    if entries and not (out / MARKER).is_file():
        raise SceneError(field, str(out), f"is a non-empty folder that holds no run (no {MARKER} marker): "
                         "a run writes only into a new or empty folder or one of an earlier run")
    for name in (MARKER, "frames"):
        p = out / name
        if p.is_symlink():
            raise SceneError(field, str(out), f"holds '{name}' as a symbolic link; a run replaces only its own "
                             "files: remove the link or choose another folder")
    if (out / "frames").exists() and not (out / "frames").is_dir():
        raise SceneError(field, str(out), "holds 'frames' that is not a folder; remove it or choose another folder")
    return out


def _holder(text: str) -> dict:
    try:
        info = json.loads(text)
        return info if isinstance(info, dict) else {}
    except ValueError:
        return {}


def _describe(h: dict) -> str:
    try:
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(h["start"])))
    except (KeyError, TypeError, ValueError, OverflowError, OSError):
        since = "?"
    return f"pid {h.get('pid', '?')} on host {h.get('host', '?')} (since {since})"


def _lock(out: Path, field: str) -> int:
    """A descriptor holding the flock of DIR/.lock, created exclusively (never through a link); the path
    is checked to still name the held file (a run that ended meanwhile removes its lock)."""
    path = out / LOCK
    for _ in range(5):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        except FileExistsError:
            try:
                fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise SceneError(field, str(out), f"holds a lock file that cannot be used: {_os_reason(exc)}; "
                                 f"remove {path}") from None
        except OSError as exc:
            raise SceneError(field, str(out), f"cannot hold a lock file: {_os_reason(exc)}") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise SceneError(field, str(out), f"holds a lock that is not a regular file; remove {path}")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held = _holder(os.pread(fd, 4096, 0).decode(errors="replace"))
            os.close(fd)
            raise SceneError(field, str(out), f"is in use by another run: {_describe(held)}; "
                             "wait for it, or choose another folder") from None
        try:
            if os.path.samestat(os.fstat(fd), os.lstat(path)):
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
    raise SceneError(field, str(out), "cannot take its lock: other runs keep taking and releasing it")


@contextmanager
def claim(out: str | Path, resume: bool = False, field: str = "--out") -> Iterator[Path]:
    """Check the folder and hold its lock for the block (nothing else is written; see `begin`)."""
    out = check_out(out, resume, field)
    fd = _lock(out, field)
    try:
        old = _holder(os.pread(fd, 4096, 0).decode(errors="replace"))
        if old:
            print(f"warning: {out}: stale lock of a run that ended without releasing it ({_describe(old)}); "
                  "taking it over", file=sys.stderr)
        me = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "start": time.time()}).encode()
        os.ftruncate(fd, 0)
        os.pwrite(fd, me, 0)
        yield out
    finally:
        try:
            if os.path.samestat(os.fstat(fd), os.lstat(out / LOCK)):
                os.unlink(out / LOCK)           # removed while held: a waiting run re-creates it
        except OSError:
            pass
        os.close(fd)                            # closing the descriptor releases the flock


def _identity(p: Path) -> list[int] | None:
    try:
        s = os.lstat(p)
    except OSError:
        return None
    return [s.st_ino, s.st_mtime_ns] if stat.S_ISREG(s.st_mode) else None


def _run_files(out: Path) -> list[str]:
    frames = sorted(f"frames/{p.name}" for p in (out / "frames").glob("frame_*.vtu")) \
        if (out / "frames").is_dir() else []
    return [*PREVIOUS, *frames]


def _marker(out: Path) -> dict:
    try:
        m = json.loads((out / MARKER).read_text())
    except (OSError, ValueError):
        return {}
    return m if isinstance(m, dict) else {}


def marker_id(out: Path) -> list[int] | None:
    """The identity (inode, mtime) of the folder's marker, None without one: changed by `begin`."""
    return _identity(out / MARKER)


def begin(out: Path, digest: str, resume: bool, summary: dict) -> None:
    """The run's first write, after its set-up: the marker (scene digest; the files an earlier run left,
    by identity, kept over a resume) and the `running` summary."""
    previous = _marker(out).get("previous", {}) if resume else \
        {n: i for n in _run_files(out) if (i := _identity(out / n)) is not None}
    atomic_write_text(out / MARKER, json.dumps({"scene_digest": digest, "pid": os.getpid(),
                                                "started": time.time(), "previous": previous}) + "\n")
    write_summary(out / "summary.json", summary)


def left_over(out: Path) -> list[str]:
    """The files an earlier run left that this run has not replaced (yet)."""
    previous = _marker(out).get("previous", {})
    return [n for n, i in previous.items() if isinstance(i, list) and _identity(out / n) == i]


def retire(out: Path) -> None:
    """After the new history and summary are written: remove what an earlier run left and this run did
    not replace (surplus frames, a checkpoint), and clear the marker's list."""
    for name in left_over(out):
        (out / name).unlink(missing_ok=True)
    m = _marker(out)
    if m.get("previous"):
        atomic_write_text(out / MARKER, json.dumps({**m, "previous": {}}) + "\n")


def fail(out: Path, summary: dict) -> None:
    """Mark the run `failed` (or `interrupted`): summary.json replaced, or, if that cannot be written
    (a full disk), overwritten in place (its blocks exist already); the files an earlier run left are named."""
    summary = {**summary, "kept_from_previous_run": left_over(out)}
    try:
        write_summary(out / "summary.json", summary)
        return
    except OSError:
        pass
    try:
        fd = os.open(out / "summary.json", os.O_WRONLY | os.O_NOFOLLOW)
    except OSError:
        return
    try:
        data = (json.dumps({k: summary[k] for k in ("status", "reason")}) + "\n").encode()
        os.pwrite(fd, data, 0)
        os.ftruncate(fd, len(data))
    except OSError:
        pass
    finally:
        os.close(fd)
