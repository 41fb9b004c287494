"""The neighbour search of `particle.pm.bonds`: on the lattice, by offsets, it finds exactly the pairs that a
k-d tree finds within the influence radius (real pairs and mirror-image pairs), on random scenes."""
import random

import numpy as np
import pytest
from scipy.spatial import cKDTree

from particle.core.scene import parse_scene
from particle.pm.bonds import build_bonds, images
from particle.pm.lattice import build_particles
from particle.pm.weights import WEIGHTS, influence_radius

MATERIAL = {"model": "elastic", "E": 2e11, "nu": 0.3, "density": 7850.0}


def random_scene(rng: random.Random) -> dict:
    D = rng.choice([0.02, 0.05])
    nx, ny = rng.randint(2, 25), rng.randint(2, 8)
    bodies = {"a": {"origin": [0.0, 0.0], "size": [nx * D, ny * D], "spacing": D, "thickness": 0.1, "material": "m"}}
    if rng.random() < 0.5:                      # a second body beside the first, touching or with a gap
        bodies["b"] = {"origin": [(nx + rng.randint(0, 3)) * D, rng.randint(0, ny) * D],
                       "size": [rng.randint(1, 6) * D, rng.randint(1, 4) * D], "spacing": D, "thickness": 0.1,
                       "material": "m"}
    symmetry = {k: {"axis": k[1], "at": 0.0} for k in ("sx", "sy") if rng.random() < 0.6}
    solver = {"t_end": 1e-3, "beta": rng.choice([1.0, 2.0, 3.0, 4.0, 6.25, 9.0]),
              "weight": rng.choice(sorted(WEIGHTS)), "method": rng.choice(["pm", "pm", "dem"])}
    return {"materials": {"m": MATERIAL}, "bodies": bodies, "symmetry": symmetry, "solver": solver}


def tree_pairs(scene, p) -> set:
    """(i, j, sx, sy) of every pair within the radius with a non-zero weight, by a k-d tree on the positions."""
    sol, D = scene.solver, p.spacing
    dem = sol.method == "dem"
    ar = D if dem else influence_radius(sol.beta, D, sol.radius_factor)
    radius = ar * (1.0 + 1e-9)
    tree = cKDTree(p.x)
    out = set()
    for x, s, real in [(p.x, (1.0, 1.0), True)] + [(x, s[:2], False) for x, _, s in images(scene, p)]:
        m = tree.sparse_distance_matrix(cKDTree(x), radius, output_type="ndarray")
        i, j = m["i"], m["j"]
        r = np.hypot(*(x[j] - p.x[i]).T)
        w = np.ones_like(r) if dem else WEIGHTS[sol.weight](r, D, ar)
        keep = (w > 0) & ((i < j) if real else True)
        out |= {(a, b, *s) for a, b in zip(i[keep].tolist(), j[keep].tolist())}
    return out


@pytest.mark.parametrize("seed", range(40))
def test_the_lattice_search_finds_the_pairs_of_a_kd_tree(seed):
    scene = parse_scene(random_scene(random.Random(seed)))
    p = build_particles(scene)
    b = build_bonds(scene, p)
    found = set(zip(b.i.tolist(), b.j.tolist(), b.sx.tolist(), b.sy.tolist()))
    assert len(found) == b.n                    # no pair twice
    assert found == tree_pairs(scene, p)
    # the geometry of each bond is that of the positions (not of the offsets)
    real = ~b.image
    assert np.array_equal(b.r0[real], np.hypot(*(p.x[b.j[real]] - p.x[b.i[real]]).T))
