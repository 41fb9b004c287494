"""Point supports and loads act as points: a simply supported elastic beam under a midspan point load,
solved statically (the limit of a slow ramp: u = K^-1 f, K of the solver's own internal forces), has one
sign of reaction at each support and a section moment under the load of P a b / S = P S / 4 (closed form,
statics of a simply supported beam), at three resolutions, in the PM and the FEM. The moment is that of
the free body left of the loaded section, sum_i R_i (x_P - x_i) over the support particles (nodes): a
support that holds two particles either side of its point resists rotation with a couple of opposite
reactions and lowers it (the mutation test)."""
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from particle.core.scene import SceneError, parse_scene
from particle.pm.model import build_model as pm_model
from reference_fem import operators
from reference_fem.solve import build_model as fem_model

L, H, A, P = 0.35, 0.05, 0.025, 1000.0     # length, depth, overhang of each support [m]; load [N]
S = L - 2 * A                               # span


def _scene(spacing: float, method: str, supports: dict | None = None, element: str = "quad2"):
    sup = supports or {"left": {"kind": "pinned", "select": {"edge": "bottom", "span": [A, A]}},
                       "right": {"kind": "roller", "fix": "y", "select": {"edge": "bottom", "span": [L - A, L - A]}}}
    return parse_scene({
        "units": {"system": "SI"},
        "materials": {"m": {"model": "elastic", "E": 3.0e10, "nu": 0.2, "density": 2400.0}},
        "bodies": {"beam": {"origin": [0.0, 0.0], "size": [L, H], "spacing": spacing, "thickness": 0.05,
                            "material": "m"}},
        "supports": sup,
        "loads": {"p": {"force": P, "direction": [0.0, -1.0], "select": {"point": [L / 2, H]},
                        "history": {"kind": "constant"}}},
        "solver": {"method": method, "t_end": 1e-4} | ({"fem_element": element} if method == "fem" else {}),
    })


def _pm_static(scene) -> tuple[np.ndarray, np.ndarray, dict]:
    """(positions (n, 2), reactions (n, 3) on the held dofs, support -> particle indices) of the static PM."""
    from particle.pm.selection import select
    m = pm_model(scene)
    n = m.particles.n
    K = np.empty((3 * n, 3 * n))
    for j in range(3 * n):                  # columns of K = -dF/dU (linear elastic, small kinematics)
        U, F = np.zeros((n, 3)), np.zeros((n, 3))
        U.ravel()[j] = 1.0
        m.internal_forces(U, F, store=False)
        K[:, j] = -F.ravel()
    f = np.zeros(3 * n)
    for dofs, base in zip(m.loads.dofs, m.loads.base):
        np.add.at(f, dofs, base)
    free = np.setdiff1d(np.arange(3 * n), m.fixed)
    u = np.zeros(3 * n)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    R = (K @ u - f).reshape(n, 3)
    held = {k: select(scene, m.particles, s.select, k)[0] for k, s in scene.supports.items()}
    return m.particles.x, R, held


def _fem_static(scene) -> tuple[np.ndarray, np.ndarray, dict]:
    """The same for the FEM (nodes, nodal reactions (n, 2), support -> node indices)."""
    m = fem_model(scene)
    D_qp = np.empty((len(m.w),) + m.groups[0].D.shape)
    for g in m.groups:
        D_qp[g.qps] = g.D
    K = operators.stiffness(m.B, D_qp, m.w).tocsr()
    f = sum(v for v, _ in m.loads)
    free = np.flatnonzero(~m.fixed)
    u = np.zeros(m.fm.n_dofs)
    u[free] = spsolve(sp.csc_matrix(K[free][:, free]), f[free])
    R = (K @ u - f).reshape(-1, m.fm.dim)
    held = {k: np.unique(np.concatenate(list(d.values())) // m.fm.dim) for k, d in m.supports.items()}
    return m.fm.nodes[:, :2], R, held


def _check(x: np.ndarray, R: np.ndarray, held: dict, x_load: float) -> tuple[bool, float]:
    """(every support's vertical reactions of one sign, section moment under the load / (P a b / S))."""
    one_sign = all(np.all(R[i, 1] >= -1e-9 * P) or np.all(R[i, 1] <= 1e-9 * P) for i in held.values())
    i = np.concatenate(list(held.values()))
    left = i[x[i, 0] < x_load]
    M = float(np.sum(R[left, 1] * (x_load - x[left, 0])))
    xl, xr = (np.average(x[h, 0], weights=R[h, 1]) for h in held.values())
    return one_sign, M / (P * (x_load - xl) * (xr - x_load) / (xr - xl)), M / (P * S / 4)


SPACINGS = (0.0125, 0.00625, 0.003125)


@pytest.mark.validation
@pytest.mark.parametrize("spacing", SPACINGS[:2] + (pytest.param(SPACINGS[2], marks=pytest.mark.slow),))
def test_pm_point_supports_carry_a_simply_supported_beams_moment(spacing):
    scene = _scene(spacing, "pm")
    x, R, held = _pm_static(scene)
    load = np.flatnonzero(np.hypot(*(x - [L / 2, H]).T) <= np.hypot(*(x - [L / 2, H]).T).min() + 1e-12)
    one_sign, _, ratio = _check(x, R, held, float(x[load[0], 0]))
    print(f"D = {spacing * 1e3:g} mm: M / (P S / 4) = {ratio:.5f}")
    assert one_sign and abs(ratio - 1.0) < 0.01


@pytest.mark.validation
@pytest.mark.parametrize("spacing", SPACINGS)
@pytest.mark.parametrize("order", ("quad1", "quad2"))
def test_fem_point_supports_carry_a_simply_supported_beams_moment(spacing, order):
    scene = _scene(spacing, "fem", element=order)
    x, R, held = _fem_static(scene)
    one_sign, _, ratio = _check(x, R, held, L / 2)
    print(f"{order}, h = {spacing * 1e3:g} mm: M / (P S / 4) = {ratio:.5f}")
    assert one_sign and abs(ratio - 1.0) < 0.01


@pytest.mark.validation
@pytest.mark.parametrize("method", ("pm", "fem"))
def test_the_check_fails_on_supports_that_hold_two_particles_either_side(method):
    # mutation: the old zero-length span, a support on the two particles (nodes) either side of its point
    D = 0.00625
    box = {"left": {"kind": "pinned", "select": {"box": [A - D / 2, 0.0, A + D / 2, D / 2]}},
           "right": {"kind": "roller", "fix": "y", "select": {"box": [L - A - D / 2, 0.0, L - A + D / 2, D / 2]}}}
    scene = _scene(D, method, box)
    x, R, held = (_pm_static if method == "pm" else _fem_static)(scene)
    assert all(len(h) >= 2 for h in held.values())
    one_sign, _, ratio = _check(x, R, held, float(x[np.argmin(np.hypot(*(x - [L / 2, H]).T)), 0]))
    print(f"{method}, two per support: one sign {one_sign}, M / (P S / 4) = {ratio:.4f}")
    assert not one_sign and ratio < 0.99


@pytest.mark.verification
def test_the_fem_refuses_a_fixed_support_on_one_node_position_by_name():
    # a node has no rotation: `fixed` on one node position would be a pin; on an edge of several it holds
    scene = _scene(0.0125, "fem", {"left": {"kind": "fixed", "select": {"edge": "bottom", "span": [A, A]}},
                                   "right": {"kind": "roller", "fix": "y", "select": {"edge": "bottom",
                                                                                      "span": [L - A, L - A]}}})
    with pytest.raises(SceneError, match=r"supports\.left\.kind.*one FEM node position"):
        fem_model(scene)
    scene = _scene(0.0125, "fem", {"left": {"kind": "fixed", "select": {"edge": "left"}}})
    assert len(fem_model(scene).supports["left"][0]) > 1
