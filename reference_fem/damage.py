"""Crack-band isotropic damage of concrete in tension (Rankine), one damage value per line of quadrature
points across the band.

Effective stress sbar = D eps (initial moduli; plane stress in 2D). The crack band of an element is the
element (width h_b = h, the square root of its in-plane area: the structured meshes have square elements,
h is their edge); a crack running on from a notch tip along the notch's mesh line lies on element edges,
and its band is the pair of elements either side of the line (h_b = 2 h, notches.tip_pairs), so that the
mirror-symmetric state does not soften two one-element bands (up to 2 G_F). The band normal is the mesh
axis a nearest to the principal direction of the band's mean effective stress (2D: x where
s_xx >= s_yy; a pair's mean over both elements). The band's quadrature points fall into lines parallel to
a (across the band; through both elements of a pair), each line L at one position along the crack, with
weight W_L = sum_{q in L} w_q = h_b l_L (per unit thickness; l_L the line's share of the crack length).
Each line is a crack band of its own:
    e_L = max(principal_1(sum_{q in L} w_q sbar_q / W_L), 0) / E,    kappa_q = max_t e_L  (q in L),
    sigma_q = (1 - d(kappa_q)) sbar_q.
Why a line: the band law turns the band strain into an opening, w = h_b (kappa - e0), which holds where
the strain is uniform across the band; the line average is the mean strain across it (kappa h_b the mean
opening), and a damage uniform across the line keeps the stress uniform across it, as the traction's
continuity asks. Along the crack the opening varies (in bending steeply), so each line softens by its own
opening, and to full softening dissipates g W_L = (G_F / h_b) h_b l_L = G_F l_L: G_F per crack area,
summed over the lines, at every h and for every element type.
(Before, one kappa per element took its most stressed line: its other lines softened by an opening they
did not have and dissipated r^2 of their G_F share, r their strain over the driving line's: 0.68 G_F
under the gradient of tests/test_fem_crackband.py; on B4 Q1 at h = 3.125 mm the band dissipated 0.76 of
what its kappa called for, and Q1 and Q2 extrapolated to peaks 4 % apart. Before that, the most
stressed point drove the element: issue 26.)
The notch: a zero-width cut shares its tip node, so the band's opening at its root, smeared over 2 h,
was taken up by the two elements beside the notch just below its tip, which stretched and softened as
one-element bands (on B4 Q1 at h = 6.25 mm 28 % of the dissipation to CMOD 0.08 mm; the peaks 4-6 %
above the cohesive reference at the finest meshes). In this model a notch is a fully open crack and a
crack is a band 2 h wide, so a notch is a slot of the two elements either side of its line, void (no
stress, no mass; notches.slot): the pair band beyond the tip starts from its flat bottom, and nothing
beside the notch softens (none of the dissipation outside the band, tested). The slot's width 2 h is
O(h) and falls to the zero-width notch with h; on B4 it lowers the load at CMOD 0.01 mm by 8 / 4 / 1.4 %
below the cohesive reference at Q1 h = 6.25 / 3.125 / 1.5625 mm (the cut: 37 / 18 / 9 % above).
What this leaves (B4, linear law, docs/model.md, the FEM crack band): Q1 and Q2 within 0.9 % of each
other from h = 6.25 mm on (at their finest, Q1 h = 0.78125 mm 1339.0 N, Q2 1.5625 mm 1338.6 N, 0.03 %;
Q2 at h = 12.5 mm is no mesh for it: its band, 25 mm, is the whole ligament), not in the asymptotic
range (the peaks move within 0.35 % / 0.58 %, at no one rate), 0.7 % below the cohesive reference at the
finest: a model-form difference of the band, not separated.
Uniaxial softening curve s(kappa) = (1 - d) E kappa, e0 = ft / E, one of the scene's laws
(`particle.core.softening`: linear, exponential, the bilinear law of fib Model Code 2010 5.1.5.2, the
curve of Cornelissen, Hordijk & Reinhardt 1986), in the band strain beyond the peak:
    s = ft phi((kappa - e0) / delta)  for kappa > e0,   e.g. linear: ft (ef - kappa) / (ef - e0), ef = e0 + delta;
                                                        exponential: ft exp(-(kappa - e0) / es), es = delta.
The energy per unit volume to full softening, g = ft e0 / 2 + ft delta PHI, is G_F / h_b (h_b the band's
width, above), so the energy per crack area is G_F at every mesh size:
delta = (G_F / h_b - ft e0 / 2) / (ft PHI)  (linear: ef = 2 G_F / (ft h_b), exponential: es = G_F / (ft h_b) - e0 / 2).
Every law needs h_b < 2 E G_F / ft^2 (else the element would snap back: refused, naming the field).
Without fracture_energy (the paper's reading): linear softening of slope Es = softening_modulus in
strain, ef = e0 + ft / Es, the same at every mesh size (no regularisation, as in the paper); with a
crack_band_length L_b > 0 that law is taken to hold over a band of width L_b, i.e.
G_F = ft^2 (1/E + 1/Es) L_b / 2, regularised as above.
Free energy psi = (1 - d) eps.D.eps / 2; dissipation of a step from strain eps' to eps:
Y (d - d') with Y = eps'.D.eps / 2, which is exactly the trapezoidal work of the stresses minus the
change of psi (so the energy balance holds to the time-integration error). Y >= 0 for small steps.
The damage is isotropic: a cracked element is also soft in compression, and its lateral stress
couples in: a band held laterally (eps_lateral = 0, as inside a body) reaches the same kappa at
(1 - nu^2) of the uniaxial-stress strain and dissipates (1 - nu^2) G_F per crack area (0.96 G_F at
nu = 0.2); at nu = 0, or under uniaxial stress, exactly G_F.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from particle.core.scene import Material, SceneError
from particle.core.softening import LAWS, band_delta, curve
from .plasticity import voigt_product


@dataclass(frozen=True)
class Softening:
    """Softening law of one material at one crack-band width."""
    E: float
    e0: float            # strain at the tensile strength
    delta: float         # band strain beyond the peak per unit of the curve's argument
    law: str             # one of particle.core.softening.LAWS
    G_F: float           # energy per crack area it dissipates [J/m2] (at band width h)
    h: float             # crack-band width [m]

    @property
    def exponential(self) -> bool:
        return self.law == "exponential"

    @property
    def ef(self) -> float:
        """linear: strain at zero stress (inf for the other laws)."""
        return self.e0 + self.delta if self.law == "linear" else np.inf

    @property
    def es(self) -> float:
        """exponential: decay strain (0 for the other laws)."""
        return self.delta if self.law == "exponential" else 0.0

    @property
    def code(self) -> int:
        """The law's index in particle.core.softening.LAWS (its compiled curve's code)."""
        return LAWS.index(self.law)

    def damage(self, kappa: np.ndarray) -> np.ndarray:
        """d(kappa) = 1 - ft phi((kappa - e0) / delta) / (E kappa) in [0, 1] (`damage_of`)."""
        k = np.asarray(kappa, float)
        return damage_array(k.ravel(), self.e0, self.delta, self.code).reshape(k.shape)


@nb.njit(cache=True, error_model="numpy")
def damage_of(kappa: float, e0: float, delta: float, law: int) -> float:
    """d = 1 - e0 phi((kappa - e0) / delta) / kappa for kappa > e0, else 0 (one point; the compiled step's)."""
    if not kappa > e0:
        return 0.0
    return 1.0 - e0 * curve((kappa - e0) / delta, law)[0] / kappa


@nb.njit(cache=True, error_model="numpy")
def damage_array(kappa: np.ndarray, e0: float, delta: float, law: int) -> np.ndarray:
    """`damage_of` over a 1-D array."""
    out = np.empty_like(kappa)
    for i in range(kappa.size):
        out[i] = damage_of(kappa[i], e0, delta, law)
    return out


def fracture_energy(mat: Material) -> tuple[float, bool]:
    """(G_F [J/m2], regularised?) of a concrete material: fracture_energy, or the band energy of the
    softening_modulus law over crack_band_length, or (0, False) for the paper's local reading."""
    p = mat.params
    if p.get("fracture_energy", 0.0) > 0.0:
        return p["fracture_energy"], True
    if p.get("crack_band_length", 0.0) > 0.0:
        ft, Es = p["tensile_strength"], p["softening_modulus"]
        return 0.5 * ft * ft * (1.0 / mat.E + 1.0 / Es) * p["crack_band_length"], True
    return 0.0, False


def softening(mat: Material, h: float) -> Softening:
    """The softening law of `mat` in elements of band width h; refuses snap-back by field name."""
    ft, E = mat.params["tensile_strength"], mat.E
    e0 = ft / E
    G_F, regular = fracture_energy(mat)
    if not regular:
        Es = mat.params["softening_modulus"]
        return Softening(E, e0, ft / Es, "linear", 0.5 * ft * (e0 + ft / Es) * h, h)
    h_max = 2.0 * E * G_F / (ft * ft)
    if h >= h_max:
        field = "fracture_energy" if mat.params.get("fracture_energy", 0.0) > 0.0 else "crack_band_length"
        raise SceneError(f"materials.{mat.name}.{field}", mat.params[field],
                         f"gives snap-back in FEM elements of band width h = {h:.4g} m: the crack band needs "
                         f"h < 2 E G_F / ft^2 = {h_max:.4g} m (refine the mesh: bodies.*.spacing or solver.fem_refine)")
    return Softening(E, e0, band_delta(G_F, ft, E, h, mat.softening), mat.softening, G_F, h)


def principal_max(s: np.ndarray) -> np.ndarray:
    """Largest principal value of (n, 3) plane or (n, 6) 3D Voigt stresses."""
    if s.shape[1] == 3:
        half = 0.5 * (s[:, 0] - s[:, 1])
        return 0.5 * (s[:, 0] + s[:, 1]) + np.sqrt(half * half + s[:, 2] * s[:, 2])
    return np.linalg.eigvalsh(_tensor(s))[:, -1]


def _tensor(s: np.ndarray) -> np.ndarray:
    """(n, 3, 3) tensors of (n, 6) 3D Voigt values (xx, yy, zz, xy, yz, xz)."""
    T = np.empty((len(s), 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = s[:, 0], s[:, 1], s[:, 2]
    T[:, 0, 1] = T[:, 1, 0] = s[:, 3]
    T[:, 1, 2] = T[:, 2, 1] = s[:, 4]
    T[:, 0, 2] = T[:, 2, 0] = s[:, 5]
    return T


def principal_min(s: np.ndarray) -> np.ndarray:
    """Smallest principal value of Voigt stresses."""
    return -principal_max(-s)


def _damage(kappa: np.ndarray, law: Softening, pairs: np.ndarray, law_pair: Softening | None) -> np.ndarray:
    d = law.damage(kappa)
    if len(pairs):
        d[pairs.ravel()] = law_pair.damage(kappa[pairs.ravel()])
    return d


def band_lines(qp0: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per mesh axis a: (n_lines, n_per_line) indices of one element's quadrature points `qp0` (n_qp, dim)
    grouped into lines parallel to a (equal other coordinates; every element is a translate)."""
    span = np.ptp(qp0, axis=0).max() or 1.0
    out = []
    for a in range(qp0.shape[1]):
        other = np.round(np.delete(qp0, a, axis=1) / span * 1e6).astype(np.int64)
        _, line = np.unique(other, axis=0, return_inverse=True)
        out.append(np.stack([np.flatnonzero(line.ravel() == k) for k in range(line.max() + 1)]))
    return tuple(out)


def _normal_axis(s: np.ndarray) -> np.ndarray:
    """Mesh axis nearest to the largest principal direction of (n, 3) plane or (n, 6) 3D Voigt stresses
    (2D: x where s_xx >= s_yy, the principal angle |theta| <= 45 deg; 3D: the eigenvector's largest component)."""
    if s.shape[1] == 3:
        return (s[:, 0] - s[:, 1] < 0.0).astype(int)
    return np.argmax(np.abs(np.linalg.eigh(_tensor(s))[1][:, :, -1]), axis=1)


def _paired(a: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Sums over the elements' first axis shared by each pair (both get the pair's sum)."""
    if len(pairs):
        a[pairs.ravel()] = np.repeat(a[pairs[:, 0]] + a[pairs[:, 1]], 2, axis=0)
    return a


def _wsum(wq: np.ndarray, s: np.ndarray | None, points) -> np.ndarray:
    """sum_p w_p s_p over the element's points `points`, in their order from 0 (the compiled step's order);
    s None: sum_p w_p."""
    acc = np.zeros(len(wq) if s is None else (len(wq), s.shape[2]))
    for p in points:
        acc = acc + (wq[:, p] if s is None else wq[:, p, None] * s[:, p])
    return acc


def band_strain(sbar: np.ndarray, wq: np.ndarray, lines: tuple[np.ndarray, ...], pairs: np.ndarray,
                E: float) -> np.ndarray:
    """Equivalent strain e per point (n_el, n_qp) from the effective stresses (n_el * n_qp, ncomp) and the
    weights wq (n_el, n_qp): each point gets the band average of its line across the band (the module
    docstring; each sum in a fixed order, `_wsum`: the compiled step gives the same bits)."""
    n_el, n_qp = wq.shape
    s = sbar.reshape(n_el, n_qp, -1)
    axis = _normal_axis(_paired(_wsum(wq, s, range(n_qp)), pairs))
    e = np.zeros((n_el, n_qp))
    for a, L in enumerate(lines):
        on = axis == a
        for line in L:
            mean = _paired(_wsum(wq, s, line), pairs) / _paired(_wsum(wq, None, line), pairs)[:, None]
            e[np.ix_(on, line)] = principal_max(mean[on])[:, None]
    return np.maximum(e, 0.0) / E


def half_work(sbar: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Y = sbar . eps / 2 per row, summed over the components in order."""
    acc = np.zeros(len(sbar))
    for c in range(sbar.shape[1]):
        acc = acc + sbar[:, c] * eps[:, c]
    return 0.5 * acc


def update(eps: np.ndarray, eps_prev: np.ndarray, D: np.ndarray, w: np.ndarray, kappa: np.ndarray,
           law: Softening, lines: tuple[np.ndarray, ...], pairs: np.ndarray = np.zeros((0, 2), int),
           law_pair: Softening | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(sigma, new kappa, damage (n_el, n_qp), dissipation [J]) for the strains (n_el * n_qp, ncomp) of the
    group's elements (element-major) at this step and the last, their weights w and kappa (n_el, n_qp);
    `lines` from `band_lines`. `pairs` (group-local element indices) are two-element bands: their lines
    run through both elements, `law_pair` (2 h)."""
    n_el = len(kappa)
    sbar = voigt_product(eps, D)
    wq = w.reshape(n_el, -1)
    d_old = _damage(kappa, law, pairs, law_pair)
    kappa = np.maximum(kappa, band_strain(sbar, wq, lines, pairs, law.E))
    d = _damage(kappa, law, pairs, law_pair)
    Y = half_work(sbar, eps_prev).reshape(n_el, -1)
    diss = float((wq * Y * (d - d_old)).sum())
    return sbar * (1.0 - d).reshape(-1, 1), kappa, d, diss
