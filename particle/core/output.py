"""Writers shared by every solver: history.csv, summary.json, frames.pvd + frames/*.vtu.

Every file is written to a temporary name in the same folder and renamed when complete, so an
interrupted run never leaves a file that looks complete.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np


def peak_memory_mb() -> float:
    """Peak resident memory of this process [MB]: VmHWM of /proc/self/status where there is one (its
    own peak; ru_maxrss is carried over an exec, so a process spawned by a large parent would report
    the parent's peak), else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def atomic_write_bytes(path: str | Path, data: bytes, sync: bool = True) -> None:
    """Write to a temporary file beside `path`, then rename: readers see the old or the new file,
    never a part. `sync` also flushes it to disk first (survives a power cut, not only a kill)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            if sync:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:              # an error or an interrupt: no temporary file left behind
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename != str(path):     # a full disk: name the file meant
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise


def atomic_write_text(path: str | Path, text: str, sync: bool = True) -> None:
    atomic_write_bytes(path, text.encode(), sync)


def units_path(path: str | Path) -> Path:
    """The units sidecar of a history file: history.csv -> history.units.json."""
    path = Path(path)
    return path.with_name(path.stem + ".units.json")


def write_history(path: str | Path, t: np.ndarray, columns: Mapping[str, np.ndarray],
                  units: Mapping[str, str]) -> None:
    """CSV that a plain `pandas.read_csv` reads: a header `t,<probe>,...` (the probe names), one row of
    numbers per recorded step (SI). The units go to the sidecar `history.units.json`
    ({"t": "s", "<probe>": "<unit>", ...}), written first."""
    names = list(columns)
    data = np.column_stack([np.asarray(t, float)] + [np.asarray(columns[n], float) for n in names]) \
        if len(t) else np.zeros((0, 1 + len(names)))
    row = ",".join(["%.10g"] * data.shape[1]) + "\n"
    body = (row * len(data)) % tuple(data.ravel().tolist())      # one C-level format of every row
    atomic_write_text(units_path(path), json.dumps({"t": "s", **{n: units[n] for n in names}}, indent=1) + "\n")
    atomic_write_text(path, ",".join(["t", *names]) + "\n" + body)


def read_history(path: str | Path):
    """The history as a pandas DataFrame (a '# units:' line of files written before the sidecar is skipped)."""
    import pandas as pd
    return pd.read_csv(path, comment="#")


def read_units(path: str | Path) -> dict[str, str]:
    """The unit of every history column, from the sidecar (or the '# units:' line of an older file)."""
    side = units_path(path)
    if side.is_file():
        return json.loads(side.read_text())
    first = Path(path).open().readline()
    if not first.startswith("# units:"):
        return {}
    return dict(item.strip().rsplit("=", 1) for item in first[len("# units:"):].split(","))


def _json_default(o: Any):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _finite(o: Any):
    """Non-finite floats become null (JSON has no NaN)."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, (float, np.floating)) and not math.isfinite(o):
        return None
    return o


def write_summary(path: str | Path, summary: Mapping[str, Any]) -> None:
    atomic_write_text(path, json.dumps(_finite(dict(summary)), indent=2, default=_json_default) + "\n")


def probe_peaks(t: np.ndarray, columns: Mapping[str, np.ndarray], units: Mapping[str, str]) -> dict:
    """Max, min and largest magnitude of every probe, with their times."""
    out = {}
    for n, y in columns.items():
        y = np.asarray(y, float)
        if y.size == 0 or not np.isfinite(y).any():
            out[n] = {"unit": units[n]}
            continue
        imax, imin = int(np.nanargmax(y)), int(np.nanargmin(y))
        iabs = imax if abs(y[imax]) >= abs(y[imin]) else imin
        out[n] = {"unit": units[n], "max": y[imax], "t_max": t[imax], "min": y[imin], "t_min": t[imin],
                  "peak_abs": abs(y[iabs]), "t_peak_abs": t[iabs]}
    return out


class FrameWriter:
    """ParaView series: frames/frame_NNNNNN.vtu plus frames.pvd listing the completed frames."""

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        (self.out / "frames").mkdir(parents=True, exist_ok=True)
        self.entries: list[tuple[float, str]] = []

    def write(self, t: float, points: np.ndarray, cells: Sequence[tuple[str, np.ndarray]],
              point_data: Mapping[str, np.ndarray], cell_data: Mapping[str, Sequence[np.ndarray]]) -> None:
        """Write one VTU (points are 2D or 3D; cell_data holds one array per cell block)."""
        import meshio
        pts = np.asarray(points, float)
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        name = f"frame_{len(self.entries):06d}.vtu"
        path = self.out / "frames" / name
        tmp = path.with_name(f".{name}.tmp.vtu")
        mesh = meshio.Mesh(pts, [(k, np.asarray(c)) for k, c in cells],
                           point_data={k: np.asarray(v) for k, v in point_data.items()},
                           cell_data={k: [np.asarray(a) for a in v] for k, v in cell_data.items()})
        meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=None)   # zlib cost 2/3 of the write
        os.replace(tmp, path)
        self.entries.append((float(t), f"frames/{name}"))
        self._write_pvd()

    def _write_pvd(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{f}"/>' for t, f in self.entries)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        atomic_write_text(self.out / "frames.pvd", text, sync=False)     # rewritten after every frame
