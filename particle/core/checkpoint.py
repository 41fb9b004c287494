"""Checkpoint container of every solver: named arrays and a JSON-able meta record in one `.npz`,
written atomically and tied to the scene digest, so a resumed run continues bit for bit.

What goes in is the driver's business (`particle.core.driver`: the stepper's state arrays and counters,
the records so far, the frames already written); this module only stores, checks and reads it back.
"""
from __future__ import annotations

import io
import json
import zipfile
import zlib
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .output import atomic_write_bytes
from .scene.schema import SceneError

NAME = "checkpoint.npz"


def save(out: Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any], digest: str) -> None:
    """Write DIR/checkpoint.npz: `arrays` as they are, `meta` and the scene `digest` as JSON."""
    buf = io.BytesIO()
    record = json.dumps({**meta, "digest": digest}).encode()
    np.savez(buf, **{"meta": np.frombuffer(record, np.uint8), **arrays})
    atomic_write_bytes(out / NAME, buf.getvalue())


def load(out: Path, digest: str, restore: Callable[[dict, dict], None]) -> None:
    """Read DIR/checkpoint.npz whole and pass (arrays, meta) to `restore`. A missing checkpoint, one of
    another scene, or one that cannot be read whole or does not fit the run (empty, truncated,
    bit-flipped: zip, CRC, JSON, key or shape errors raised here or by `restore`) is refused by name."""
    path = out / NAME
    if not path.is_file():
        raise SceneError("--resume", str(out), f"holds no {NAME} to resume from")
    try:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}          # read (and CRC-check) everything before any use
        meta = json.loads(bytes(arrays.pop("meta")).decode())
        if not isinstance(meta, dict):
            raise ValueError("its meta record is not a table")
        if meta.get("digest") != digest:
            raise SceneError("--resume", str(out), "was written by a different scene (or other --set values)")
        restore(arrays, meta)
    except SceneError:
        raise
    except (OSError, EOFError, ValueError, KeyError, TypeError, IndexError, zipfile.BadZipFile, zlib.error) as exc:
        raise SceneError("--resume", str(path), f"is unreadable ({type(exc).__name__}: {exc}); the checkpoint "
                         "is damaged, start the run again without --resume") from None


def check_shapes(saved: Mapping[str, np.ndarray], live: Mapping[str, np.ndarray]) -> None:
    """Raise ValueError unless `saved` holds every array of `live` with the same shape (before anything
    is copied, so a refused checkpoint leaves the run as it was)."""
    for k, a in live.items():
        if k not in saved:
            raise KeyError(f"{k} is missing")
        if saved[k].shape != np.shape(a):
            raise ValueError(f"{k} has shape {saved[k].shape}, the run needs {np.shape(a)}")
