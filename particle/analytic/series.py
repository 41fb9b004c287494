"""Series (modal) solution of a simply supported beam under a midspan load (paper eq. 10).

Mode n (odd n only are excited at midspan) obeys  q'' + w_n^2 q = f_n P(t),  solved in closed
form for a piecewise-linear P(t) (Duhamel integral per linear segment). Euler-Bernoulli:
w_n = (n pi)^2 sqrt(EI / (m_B L^4)), static amplitude u0_n = 2 P0 / (m_B L w_n^2) (SPEC §6: the
printed u0 lacks 2/L). Timoshenko (shear coefficient kappa, rotary inertia): two branches per n from
the 2x2 eigenproblem of (w, psi) = (W sin kx, Psi cos kx), k = n pi / L.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Beam:
    """Rectangular beam (SI): span L, depth h, width b, E, nu, density rho."""
    L: float
    h: float
    b: float
    E: float
    nu: float
    rho: float
    kappa: float = 5.0 / 6.0
    shear_scale: float = 1.0          # multiplies kappa G A (e.g. 1/2: the beta = 1 lattice's G/2)

    @property
    def A(self) -> float:
        return self.b * self.h

    @property
    def I(self) -> float:
        return self.b * self.h ** 3 / 12.0

    @property
    def G(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))

    @property
    def EI(self) -> float:
        return self.E * self.I

    @property
    def rhoA(self) -> float:
        return self.rho * self.A

    @property
    def rhoI(self) -> float:
        return self.rho * self.I

    @property
    def kGA(self) -> float:
        return self.shear_scale * self.kappa * self.G * self.A

    def static_midspan(self, P: float, shear: bool = False) -> float:
        """P L^3 / 48 EI (+ P L / 4 kappa G A with shear)."""
        d = P * self.L ** 3 / (48.0 * self.EI)
        return d + (P * self.L / (4.0 * self.kGA) if shear else 0.0)


@dataclass(frozen=True)
class LayeredBeam(Beam):
    """A section of horizontal layers (y0, y1, E, nu, rho) of width b (a transformed RC section):
    EI about the elastic centroid, mass and rotary inertia per length, kappa G A from the layers."""
    layers: tuple = ()

    def _centroid(self) -> float:
        return sum(E * (y1 - y0) * (y0 + y1) / 2 for y0, y1, E, _, _ in self.layers) / \
            sum(E * (y1 - y0) for y0, y1, E, _, _ in self.layers)

    def _second(self, w) -> float:
        c = self._centroid()
        return sum(w(E, nu, rho) * self.b * ((y1 - c) ** 3 - (y0 - c) ** 3) / 3 for y0, y1, E, nu, rho in self.layers)

    @property
    def EI(self) -> float:
        return self._second(lambda E, nu, rho: E)

    @property
    def rhoI(self) -> float:
        return self._second(lambda E, nu, rho: rho)

    @property
    def rhoA(self) -> float:
        return sum(rho * (y1 - y0) * self.b for y0, y1, _, _, rho in self.layers)

    @property
    def kGA(self) -> float:
        return self.shear_scale * self.kappa * sum(E / (2 * (1 + nu)) * (y1 - y0) * self.b
                                                   for y0, y1, E, nu, _ in self.layers)


@dataclass(frozen=True)
class Modes:
    """Modal data for the midspan response: frequency w, midspan participation f*phi(L/2) per unit P."""
    omega: np.ndarray
    gain: np.ndarray


def euler_bernoulli_modes(beam: Beam, tol: float = 1e-7, n_max: int = 2001) -> Modes:
    """Odd modes until the static gain of the next one is below tol of the sum."""
    m = beam.rhoA
    om, gain = [], []
    for n in range(1, n_max + 1, 2):
        w = (n * np.pi) ** 2 * np.sqrt(beam.EI / (m * beam.L ** 4))
        g = 2.0 / (m * beam.L)            # f_n phi_n(L/2) with phi = sin(n pi x / L), sin^2(n pi/2) = 1
        om.append(w)
        gain.append(g)
        if g / w ** 2 < tol * sum(gi / wi ** 2 for gi, wi in zip(gain, om)):
            break
    return Modes(np.array(om), np.array(gain))


def timoshenko_modes(beam: Beam, tol: float = 1e-7, n_max: int = 2001) -> Modes:
    """Both branches of each odd mode; gain = W^2 sin^2(kL/2) / (modal mass) per unit load."""
    rhoA, rhoI, kGA, EI = beam.rhoA, beam.rhoI, beam.kGA, beam.EI
    om, gain = [], []
    for n in range(1, n_max + 1, 2):
        k = n * np.pi / beam.L
        for lam, v in zip(*_eig2(kGA * k * k, -kGA * k, EI * k * k + kGA, rhoA, rhoI)):
            mass = (rhoA * v[0] ** 2 + rhoI * v[1] ** 2) * beam.L / 2.0
            om.append(np.sqrt(lam))
            gain.append(v[0] ** 2 / mass)          # sin^2(n pi / 2) = 1
        static = [g / w ** 2 for g, w in zip(gain, om)]
        if sum(static[-2:]) < tol * sum(static):
            break
    return Modes(np.array(om), np.array(gain))


def _eig2(a: float, b: float, d: float, m1: float, m2: float) -> tuple[tuple[float, float], tuple]:
    """Eigenvalues (ascending) and eigenvectors of K v = lam M v, K = [[a, b], [b, d]], M = diag(m1, m2),
    in closed form: lam_2 = (p + sqrt(p^2 - 4 q)) / 2 with p = a/m1 + d/m2, q = det K / det M, and
    lam_1 = q / lam_2 (no cancellation); v from the row of K - lam M with the larger entries."""
    p, q = a / m1 + d / m2, (a * d - b * b) / (m1 * m2)
    hi = 0.5 * (p + np.sqrt(max(p * p - 4.0 * q, 0.0)))
    lams = (q / hi, hi)
    vecs = []
    for lam in lams:
        r1, r2 = (-b, a - lam * m1), (d - lam * m2, -b)
        vecs.append(r1 if abs(r1[0]) + abs(r1[1]) >= abs(r2[0]) + abs(r2[1]) else r2)
    return lams, tuple(vecs)


def midspan_response(modes: Modes, t: np.ndarray, load_times, load_values) -> np.ndarray:
    """Midspan displacement (along the load) for P(t) piecewise linear through the given points.

    Per mode, on each segment with P = p0 + s (tau - t0):  q = P/w^2 + A cos w(t - t0) + B sin w(t - t0),
    A = q0 - p0/w^2, B = (dq0 - s/w^2)/w.  P is constant after the last point and zero before the first.
    """
    t = np.asarray(t, float)
    tk = np.asarray(load_times, float)
    pk = np.asarray(load_values, float)
    if tk[0] > 0:
        tk, pk = np.concatenate([[0.0], tk]), np.concatenate([[0.0], pk])
    w = modes.omega[:, None]
    g = modes.gain[:, None]
    out = np.zeros_like(t)
    q0 = np.zeros((len(modes.omega), 1))
    dq0 = np.zeros_like(q0)
    bounds = list(tk) + [np.inf]
    for k in range(len(tk)):
        t0, t1 = bounds[k], bounds[k + 1]
        p0 = pk[k]
        s = (pk[k + 1] - pk[k]) / (t1 - t0) if k + 1 < len(tk) and t1 > t0 else 0.0
        A = q0 - g * p0 / w ** 2
        B = (dq0 - g * s / w ** 2) / w
        sel = (t >= t0) & (t < t1)
        if sel.any():
            tau = t[sel] - t0
            out[sel] = float(np.sum(g / w ** 2)) * (p0 + s * tau) + harmonic_sum(w[:, 0], A[:, 0] - 1j * B[:, 0], tau)
        if np.isfinite(t1):
            tau = t1 - t0
            q0, dq0 = (g * (p0 + s * tau) / w ** 2 + A * np.cos(w * tau) + B * np.sin(w * tau),
                       g * s / w ** 2 - A * w * np.sin(w * tau) + B * w * np.cos(w * tau))
    return out


def harmonic_sum(w: np.ndarray, c: np.ndarray, tau: np.ndarray, block: int = 128) -> np.ndarray:
    """sum_m Re(c_m exp(i w_m tau)) at every tau (= sum_m a_m cos w_m tau + b_m sin w_m tau, c = a - i b).

    Equally spaced tau (tau_k = tau_0 + k h, k = j block + l) as one complex matrix product:
    exp(i w (tau_0 + j block h)) exp(i w l h), so only (modes x (n / block + block)) exponentials are
    evaluated instead of modes x n cosines and sines; otherwise directly, in chunks of tau."""
    tau = np.asarray(tau, float)
    n = len(tau)
    if n > 2 * block:
        h = (tau[-1] - tau[0]) / (n - 1)
        k = np.arange(n)
        if h > 0 and np.max(np.abs(tau - (tau[0] + k * h))) <= 1e-12 * np.max(np.abs(tau)):
            nb = -(-n // block)
            head = np.exp(1j * np.outer(tau[0] + block * h * np.arange(nb), w)) * c      # (blocks, modes)
            tail = np.exp(1j * np.outer(w, h * np.arange(block)))                         # (modes, block)
            return (head @ tail).real.reshape(-1)[:n]
    out = np.empty(n)
    for lo in range(0, n, 4096):
        z = np.exp(1j * np.outer(tau[lo:lo + 4096], w))
        out[lo:lo + 4096] = (z @ c).real
    return out


def first_peak(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """First local maximum of y (sampled), refined by a parabola through the three samples."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    i = next((k for k in range(1, len(y) - 1) if y[k] >= y[k - 1] and y[k] > y[k + 1] and y[k] > 0), None)
    if i is None:
        k = int(np.argmax(y))
        return float(y[k]), float(t[k])
    return _parabola(t[i - 1:i + 2], y[i - 1:i + 2])


def _parabola(t3: np.ndarray, y3: np.ndarray) -> tuple[float, float]:
    c = np.polyfit(t3 - t3[1], y3, 2)
    if c[0] >= 0:
        return float(y3[1]), float(t3[1])
    tm = -c[1] / (2 * c[0])
    return float(np.polyval(c, tm)), float(t3[1] + tm)


def period(t: np.ndarray, y: np.ndarray, after: float) -> float:
    """Mean spacing of successive local maxima of y after time `after` (free vibration)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    peaks = [_parabola(t[k - 1:k + 2], y[k - 1:k + 2])[1] for k in range(1, len(y) - 1)
             if t[k] > after and y[k] >= y[k - 1] and y[k] > y[k + 1] and y[k] > 0.5 * np.max(y)]
    if len(peaks) < 2:
        return float("nan")
    return float(np.mean(np.diff(peaks)))
