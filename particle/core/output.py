"""Writers shared by every solver: history.csv, summary.json, frames.pvd + frames/*.vtu.

Every file is written to a temporary name in the same folder and renamed when complete, so an
interrupted run never leaves a file that looks complete.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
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


POINT_UNITS = {"displacement": "m", "velocity": "m/s", "rotation": "rad", "stress_xx": "Pa", "stress_yy": "Pa",
               "stress_xy": "Pa", "von_mises": "Pa", "eq_plastic_strain": "-", "damage": "-", "material": "-"}
"""The point data of every solver's frames, name -> unit (the same names, locations and units in each)."""
CELL_UNITS = {"cell_kind": "-", "normal_stress": "Pa", "shear_stress": "Pa", "von_mises": "Pa",
              "eq_plastic_strain": "-", "damage": "-",
              **{f"stress_{c}": "Pa" for c in ("xx", "yy", "zz", "xy", "yz", "xz")}}
"""The units of the cell data the solvers share (a solver adds its own, e.g. the spring laws' state)."""


VTU_COMMENT = "This file was created by particle-vv (particle.core.output.vtu_bytes)"
VTK_CELL_TYPES = {"vertex": 1, "line": 3, "triangle": 5, "quad": 9, "tetra": 10, "hexahedron": 12}
"""VTK's cell type of every cell block a frame may hold (meshio's names; for these VTK's node order is meshio's)."""
VTU_TYPES = {np.dtype(n.lower()): n for n in ("Float32", "Float64", "Int8", "Int16", "Int32", "Int64", "UInt8",
                                              "UInt16", "UInt32", "UInt64")}
"""The VTU type name (Float64, Int32, UInt8, ...) of every array dtype a frame may hold."""


def vtu_bytes(points: np.ndarray, cells: Sequence[tuple[str, np.ndarray]], point_data: Mapping[str, np.ndarray],
              cell_data: Mapping[str, Sequence[np.ndarray]], field_data: Mapping[str, bytes]) -> bytes:
    """A VTK XML UnstructuredGrid built in memory in one pass: every array as raw bytes in the appended
    data block (`encoding="raw"`, each preceded by its byte count as UInt64: no base64, which cost 2/3 of
    writing a frame), as ParaView writes them; FieldData (which meshio's writer cannot hold): each entry of
    `field_data` an ASCII UInt8 array of its bytes. Points (P, 3); `cells` (cell type of VTK_CELL_TYPES,
    connectivity) blocks; `cell_data` one array per block. Read by VTK (ParaView, pyvista) and meshio."""
    blocks = [(kind, np.asarray(c)) for kind, c in cells]
    unknown = [kind for kind, _ in blocks if kind not in VTK_CELL_TYPES]
    if unknown:
        raise ValueError(f"frame cell type {unknown[0]!r}: one of {', '.join(VTK_CELL_TYPES)}")
    conn = np.concatenate([c.ravel() for _, c in blocks])
    offsets = np.cumsum(np.repeat([c.shape[1] for _, c in blocks], [len(c) for _, c in blocks]), dtype=conn.dtype)
    types = np.concatenate([np.full(len(c), VTK_CELL_TYPES[kind]) for kind, c in blocks])
    sections = {"Points": {"Points": points}, "Cells": {"connectivity": conn, "offsets": offsets, "types": types},
                "PointData": point_data,
                "CellData": {n: np.concatenate([np.asarray(a) for a in v]) for n, v in cell_data.items()}}
    xml, raw, at = [], [b"_"], 0
    for tag, arrays in sections.items():
        if not arrays:
            continue
        xml.append(f"<{tag}>")
        for name, a in arrays.items():
            a = np.ascontiguousarray(a)
            a = a.astype(a.dtype.newbyteorder("="), copy=False)
            kind = VTU_TYPES.get(a.dtype)
            if kind is None:
                raise ValueError(f"frame array {name!r} has dtype {a.dtype}: one of {', '.join(VTU_TYPES.values())}")
            comps = f' NumberOfComponents="{a.shape[1]}"' if a.ndim == 2 else ""
            xml.append(f'<DataArray type="{kind}" Name="{name}"{comps} format="appended" offset="{at}"/>')
            raw += [np.uint64(a.nbytes).tobytes(), memoryview(a).cast("B")]
            at += 8 + a.nbytes
        xml.append(f"</{tag}>")
    fields = "".join(f'<DataArray type="UInt8" Name="{n}" NumberOfTuples="{len(b)}" format="ascii">\n'
                     + " ".join(map(str, b)) + "\n</DataArray>\n" for n, b in field_data.items())
    order = "LittleEndian" if sys.byteorder == "little" else "BigEndian"
    head = (f'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="{order}" '
            f'header_type="UInt64">\n<!--{VTU_COMMENT}-->\n<UnstructuredGrid>\n'
            + (f"<FieldData>\n{fields}</FieldData>\n" if fields else "")
            + f'<Piece NumberOfPoints="{len(points)}" NumberOfCells="{len(types)}">\n' + "\n".join(xml)
            + '\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding="raw">\n')
    return b"".join([head.encode(), *raw, b"\n</AppendedData>\n</VTKFile>\n"])


def frame_units(mesh: Any) -> dict[str, dict[str, str]]:
    """{"point_data": {name: unit}, "cell_data": {name: unit}} of a frame read back with meshio or pyvista:
    the JSON text the field-data array `units` holds (UTF-8 bytes as uint8, readable by every VTK reader)."""
    return json.loads(bytes(np.asarray(mesh.field_data["units"], np.uint8).ravel()).decode())


PVD_EVERY_S = 1.0
"""During a run frames.pvd is rewritten at most once per this many seconds of wall time (and after the first
frame, and at the end of the run, `FrameWriter.flush`): replacing it after every frame cost more than writing
the frame (about 0.2 ms of CPU time and up to 2.5 ms of wall time on ext4, which writes a file back when it is
renamed over an existing one)."""


class FrameWriter:
    """ParaView series: frames/frame_NNNNNN.vtu plus frames.pvd listing completed frames only (after the
    first frame, at most PVD_EVERY_S behind during the run, all of them once the run has ended: `flush`);
    every array's unit in the field data `units` (`frame_units`). Each frame is written under a temporary
    name and renamed when complete (no fsync: a frame is not worth a flush to disk)."""

    def __init__(self, out_dir: str | Path):
        self.out = Path(out_dir)
        (self.out / "frames").mkdir(parents=True, exist_ok=True)
        self.entries: list[tuple[float, str]] = []
        self.listed = -1                    # the frames frames.pvd lists (-1: not written by this writer)
        self.listed_at = 0.0                # perf_counter of that write

    def write(self, t: float, points: np.ndarray, cells: Sequence[tuple[str, np.ndarray]],
              point_data: Mapping[str, np.ndarray], cell_data: Mapping[str, Sequence[np.ndarray]],
              units: Mapping[str, str]) -> None:
        """Write one VTU (points are 2D or 3D; cell_data holds one array per cell block; `units` the unit of
        every array by name: an array without one is refused, naming it)."""
        missing = sorted(set(point_data) - set(units)) + sorted(set(cell_data) - set(units))
        if missing:
            raise ValueError(f"frame arrays without a unit: {', '.join(missing)}")
        stated = json.dumps({"point_data": {k: units[k] for k in point_data},
                             "cell_data": {k: units[k] for k in cell_data}})
        pts = np.asarray(points, float)
        if pts.shape[1] == 2:
            pts = np.column_stack([pts, np.zeros(len(pts))])
        name = f"frame_{len(self.entries):06d}.vtu"
        data = vtu_bytes(pts, cells, point_data, cell_data, {"units": stated.encode()})
        atomic_write_bytes(self.out / "frames" / name, data, sync=False)
        self.entries.append((float(t), f"frames/{name}"))
        if self.listed < 0 or time.perf_counter() - self.listed_at >= PVD_EVERY_S:
            self.flush()

    def flush(self) -> None:
        """Rewrite frames.pvd to list every frame written so far (the driver calls it when the run ends)."""
        if self.listed == len(self.entries):
            return
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{f}"/>' for t, f in self.entries)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        atomic_write_text(self.out / "frames.pvd", text, sync=False)
        self.listed, self.listed_at = len(self.entries), time.perf_counter()
