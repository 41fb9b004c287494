"""Checkpoints: the complete state of a particle run, written atomically, so a resumed run continues
bit for bit (displacements, half-step velocities, spring state and stresses, energy accumulators,
the history recorded so far and the frames already written)."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from .integrate import Stepper
from .output import atomic_write_bytes
from .scene import SceneError

NAME = "checkpoint.npz"


def save(out: Path, stepper: Stepper, digest: str, record: dict) -> None:
    """record: t (list), samples (records x probe samples, see ProbeSet), frames (list of (t, file))."""
    arrays = {"U": stepper.U, "V": stepper.V, "f_prev": stepper.f_prev, "u_prev": stepper.u_prev,
              "t": np.asarray(record["t"], float), "samples": np.asarray(record["samples"], float)}
    for k, g in enumerate(stepper.model.groups):
        arrays[f"st{k}"], arrays[f"sn{k}"], arrays[f"tau{k}"] = g.st, g.sn, g.tau
    meta = {"n": stepper.n, "external": stepper.external, "scale": stepper.scale, "dt": stepper.dt,
            "digest": digest, "frames": record["frames"]}
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)
    atomic_write_bytes(out / NAME, buf.getvalue())


def load(out: Path, stepper: Stepper, digest: str) -> dict:
    """Restore `stepper` from DIR/checkpoint.npz; return the record saved with it."""
    path = out / NAME
    if not path.is_file():
        raise SceneError("--resume", str(out), f"holds no {NAME} to resume from")
    with np.load(path) as z:
        meta = json.loads(bytes(z["meta"]).decode())
        if meta["digest"] != digest:
            raise SceneError("--resume", str(out), "was written by a different scene (or other --set values)")
        stepper.U[...] = z["U"]
        stepper.V[...] = z["V"]
        stepper.f_prev, stepper.u_prev = z["f_prev"].copy(), z["u_prev"].copy()
        for k, g in enumerate(stepper.model.groups):
            g.st[...], g.sn[...], g.tau[...] = z[f"st{k}"], z[f"sn{k}"], z[f"tau{k}"]
        record = {"t": list(z["t"]), "samples": z["samples"].copy(),
                  "frames": [tuple(f) for f in meta["frames"]]}
    stepper.n, stepper.external, stepper.scale, stepper.dt = meta["n"], meta["external"], meta["scale"], meta["dt"]
    return record
