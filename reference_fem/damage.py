"""Crack-band isotropic damage of concrete in tension (Rankine), one damage value per element.

Effective stress sbar = D eps (initial moduli; plane stress in 2D). The equivalent strain of an element
is the largest principal effective stress over its quadrature points, divided by E, and kappa is its
largest value so far (the element is the crack band: it cracks where its most stressed point reaches
ft, and softens as a whole):
    e = max_q max(sbar_1, 0) / E,   kappa = max_t e,   sigma = (1 - d(kappa)) D eps at every point of the element.
Uniaxial softening curve s(kappa) = (1 - d) E kappa, e0 = ft / E:
    linear:       s = ft (ef - kappa) / (ef - e0) for e0 < kappa < ef, 0 beyond
    exponential:  s = ft exp(-(kappa - e0) / es)
The energy per unit volume to full softening, g = ft ef / 2 (linear) or ft (e0 / 2 + es) (exponential),
is G_F / h with h the crack-band width of the element = the square root of its in-plane area (the
structured meshes have square elements: h is their edge), so the energy per crack area is G_F at every
mesh size:  ef = 2 G_F / (ft h),  es = G_F / (ft h) - e0 / 2.  Both need h < 2 E G_F / ft^2 (else the
element would snap back: refused, naming the field).
A crack running on from a notch tip along the notch's mesh line lies on element edges: its band is the
pair of elements either side of the line (width 2 h, one kappa for both; notches.tip_pairs), so that the
mirror-symmetric state does not soften two one-element bands, which would dissipate up to 2 G_F.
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

import numpy as np

from particle.core.scene import Material, SceneError


@dataclass(frozen=True)
class Softening:
    """Softening law of one material at one crack-band width."""
    E: float
    e0: float            # strain at the tensile strength
    ef: float            # linear: strain at zero stress
    es: float            # exponential: decay strain (0 for linear)
    exponential: bool
    G_F: float           # energy per crack area it dissipates [J/m2] (at band width h)
    h: float             # crack-band width [m]

    def damage(self, kappa: np.ndarray) -> np.ndarray:
        """d(kappa) in [0, 1]."""
        k = np.maximum(kappa, self.e0)
        if self.exponential:
            d = 1.0 - self.e0 / k * np.exp(-(k - self.e0) / self.es)
        else:
            d = 1.0 - self.e0 * np.maximum(self.ef - k, 0.0) / (k * (self.ef - self.e0))
        return np.where(kappa > self.e0, d, 0.0)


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
        ef = e0 + ft / Es
        return Softening(E, e0, ef, 0.0, False, 0.5 * ft * ef * h, h)
    h_max = 2.0 * E * G_F / (ft * ft)
    if h >= h_max:
        field = "fracture_energy" if mat.params.get("fracture_energy", 0.0) > 0.0 else "crack_band_length"
        raise SceneError(f"materials.{mat.name}.{field}", mat.params[field],
                         f"gives snap-back in FEM elements of band width h = {h:.4g} m: the crack band needs "
                         f"h < 2 E G_F / ft^2 = {h_max:.4g} m (refine the mesh: bodies.*.spacing or solver.fem_refine)")
    if mat.softening == "exponential":
        return Softening(E, e0, np.inf, G_F / (ft * h) - 0.5 * e0, True, G_F, h)
    return Softening(E, e0, 2.0 * G_F / (ft * h), 0.0, False, G_F, h)


def principal_max(s: np.ndarray) -> np.ndarray:
    """Largest principal value of (n, 3) plane or (n, 6) 3D Voigt stresses."""
    if s.shape[1] == 3:
        half = 0.5 * (s[:, 0] - s[:, 1])
        return 0.5 * (s[:, 0] + s[:, 1]) + np.sqrt(half * half + s[:, 2] * s[:, 2])
    T = np.empty((len(s), 3, 3))
    T[:, 0, 0], T[:, 1, 1], T[:, 2, 2] = s[:, 0], s[:, 1], s[:, 2]
    T[:, 0, 1] = T[:, 1, 0] = s[:, 3]
    T[:, 1, 2] = T[:, 2, 1] = s[:, 4]
    T[:, 0, 2] = T[:, 2, 0] = s[:, 5]
    return np.linalg.eigvalsh(T)[:, -1]


def principal_min(s: np.ndarray) -> np.ndarray:
    """Smallest principal value of Voigt stresses."""
    return -principal_max(-s)


def _damage(kappa: np.ndarray, law: Softening, pairs: np.ndarray, law_pair: Softening | None) -> np.ndarray:
    d = law.damage(kappa)
    if len(pairs):
        d[pairs.ravel()] = law_pair.damage(kappa[pairs.ravel()])
    return d


def update(eps: np.ndarray, eps_prev: np.ndarray, D: np.ndarray, w: np.ndarray, kappa: np.ndarray,
           law: Softening, pairs: np.ndarray = np.zeros((0, 2), int), law_pair: Softening | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(sigma, new kappa, damage per element, dissipation [J]) for the strains (n_el * n_qp, ncomp) of
    the group's elements (element-major) at this step and the last, their weights w and kappa (n_el,).
    `pairs` (group-local element indices) are two-element bands: one kappa (the larger), `law_pair` (2 h)."""
    n_el = len(kappa)
    sbar = eps @ D
    wq = w.reshape(n_el, -1)
    d_old = _damage(kappa, law, pairs, law_pair)
    e = np.maximum(principal_max(sbar).reshape(n_el, -1).max(axis=1), 0.0) / law.E
    if len(pairs):
        e[pairs.ravel()] = np.repeat(e[pairs].max(axis=1), 2)
    kappa = np.maximum(kappa, e)
    d = _damage(kappa, law, pairs, law_pair)
    Y = 0.5 * np.einsum("qc,qc->q", sbar, eps_prev)
    diss = float(((wq * Y.reshape(n_el, -1)).sum(axis=1) * (d - d_old)).sum())
    return sbar * np.repeat(1.0 - d, wq.shape[1])[:, None], kappa, d, diss
