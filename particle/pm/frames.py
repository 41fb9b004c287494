"""ParaView frame content of the particle model: particles as vertex cells, bonds as line cells.

Point data (`POINT_FIELDS`, the same names, locations and units as the FEM's frames,
`reference_fem.frames`): displacement [m] and velocity [m/s] (3 components, z = 0), rotation [rad],
stress_xx, stress_yy, stress_xy [Pa] (the particle's virial average), von_mises [Pa] (plane stress, of
those components), eq_plastic_strain and damage [-] (NaN: the lattice carries them per spring, not per
particle), material (int32, the index in the scene's `[materials]`). Cell data: cell_kind (int8:
0 particle, 1 bond), normal_stress and shear_stress [Pa] and every state variable of the spring laws
in use, on the bond cells; NaN on the particle cells, where they do not exist.
"""
from __future__ import annotations

import numpy as np

from .contact import frame_bodies
from .model import Model
from .probes import State, particle_stress

POINT_FIELDS = {"displacement": "m", "velocity": "m/s", "rotation": "rad", "stress_xx": "Pa", "stress_yy": "Pa",
                "stress_xy": "Pa", "von_mises": "Pa", "eq_plastic_strain": "-", "damage": "-", "material": "-"}


def von_mises_plane(sig: np.ndarray) -> np.ndarray:
    """Plane-stress von Mises stress sqrt(sxx^2 - sxx syy + syy^2 + 3 sxy^2) of (n, 3) components."""
    return np.sqrt(np.maximum(sig[:, 0] ** 2 - sig[:, 0] * sig[:, 1] + sig[:, 1] ** 2 + 3.0 * sig[:, 2] ** 2, 0.0))


def frame_data(model: Model, s: State) -> tuple:
    """(points, cells, point_data, cell_data) for `FrameWriter.write`; points are the reference
    positions (apply ParaView's Warp By Vector with `displacement` for the deformed shape)."""
    p, b = model.particles, model.bonds
    sn, tau = model.bond_stress()
    sig = particle_stress(model, sn, tau)
    real = np.flatnonzero(~b.image)
    z, none = np.zeros(p.n), np.full(p.n, np.nan)
    point_data = {
        "displacement": np.column_stack([s.U[:, 0], s.U[:, 1], z]),
        "velocity": np.column_stack([s.V[:, 0], s.V[:, 1], z]),
        "rotation": s.U[:, 2].copy(),
        "stress_xx": sig[:, 0], "stress_yy": sig[:, 1], "stress_xy": sig[:, 2],
        "von_mises": von_mises_plane(sig), "eq_plastic_strain": none, "damage": none,
        "material": p.material.astype(np.int32),
    }
    cells = [("vertex", np.arange(p.n)[:, None]), ("line", np.column_stack([b.i[real], b.j[real]]))]
    cell_data = {"cell_kind": [np.zeros(p.n, np.int8), np.ones(len(real), np.int8)],
                 "normal_stress": [none, sn[real]], "shear_stress": [none, tau[real]]}
    for name, values in model.bond_state().items():
        cell_data[name] = [none, values[real]]
    if model.scene.rigid:
        return frame_bodies(model.scene, s.rigid, (p.x, cells, point_data, cell_data))
    return p.x, cells, point_data, cell_data
