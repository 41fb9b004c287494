"""ParaView frame content of the particle model: particles as vertex cells, bonds as line cells."""
from __future__ import annotations

import numpy as np

from .contact import frame_bodies
from .model import Model
from .probes import State, particle_stress


def frame_data(model: Model, s: State) -> tuple:
    """(points, cells, point_data, cell_data) for `FrameWriter.write`; points are the reference
    positions (apply ParaView's Warp By Vector with `displacement` for the deformed shape)."""
    p, b = model.particles, model.bonds
    sn, tau = model.bond_stress()
    sig = particle_stress(model, sn, tau)
    real = np.flatnonzero(~b.image)
    z = np.zeros(p.n)
    point_data = {
        "displacement": np.column_stack([s.U[:, 0], s.U[:, 1], z]),
        "velocity": np.column_stack([s.V[:, 0], s.V[:, 1], z]),
        "rotation": s.U[:, 2].copy(),
        "stress_xx": sig[:, 0], "stress_yy": sig[:, 1], "stress_xy": sig[:, 2],
        "material": p.material.astype(float),
    }
    cells = [("vertex", np.arange(p.n)[:, None]), ("line", np.column_stack([b.i[real], b.j[real]]))]
    zb = np.zeros(p.n)
    cell_data = {"cell_kind": [zb, np.ones(len(real))],
                 "normal_stress": [zb, sn[real]], "shear_stress": [zb, tau[real]]}
    for name, values in model.bond_state().items():
        cell_data[name] = [zb, values[real]]
    if model.scene.rigid:
        return frame_bodies(model.scene, s.rigid, (p.x, cells, point_data, cell_data))
    return p.x, cells, point_data, cell_data
