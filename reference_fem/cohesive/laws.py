"""Traction-separation laws sigma(w) of a cohesive crack in concrete (mode I), as plain numpy functions.

Each law takes the opening w [m] (array), the tensile strength f_t [Pa] and the fracture energy G_F [J/m2],
and gives the traction sigma(w) [Pa], its tangent dsigma/dw [Pa/m] and the work W(w) = int_0^w sigma dw'
[J/m2], closed form; W(w_c) = G_F (exponential: W(inf) = G_F). sigma = 0 for w >= w_c.

- linear (Hillerborg, Modeer & Petersson 1976, Cem. Concr. Res. 6, 773-781):
  sigma = f_t (1 - w / w_c), w_c = 2 G_F / f_t.
- exponential (e.g. Bazant & Planas 1998, Fracture and Size Effect in Concrete and Other Quasibrittle
  Materials, CRC Press, ch. 7):
  sigma = f_t exp(-f_t w / G_F), w_c = inf.
- bilinear: the bilinear law of fib Model Code 2010 (fib Bulletins 65/66, 2012, 5.1.5.2):
  sigma = f_t (1 - 0.8 w / w_1) for w <= w_1, f_t (0.25 - 0.05 w / w_1) for w_1 < w <= w_c,
  w_1 = G_F / f_t, w_c = 5 G_F / f_t (the kink at 0.2 f_t).
- petersson1981: bilinear law of Petersson (1981), Report TVBM-1006, Lund Institute of Technology:
  kink at (w_1, f_t / 3), w_1 = 0.8 G_F / f_t, w_c = 3.6 G_F / f_t.
- cornelissen: Cornelissen, Hordijk & Reinhardt (1986), Heron 31(2), 45-56:
  sigma / f_t = (1 + (c1 x)^3) exp(-c2 x) - x (1 + c1^3) exp(-c2), x = w / w_c, c1 = 3, c2 = 6.93,
  w_c = 5.14 G_F / f_t (the paper's rounding of 1 / int_0^1 sigma / f_t dx = 5.136; W(w_c) = 1.0008 G_F).
"""
from __future__ import annotations

from math import factorial
from typing import Callable, NamedTuple

import numpy as np

C1, C2, CHR_WC = 3.0, 6.93, 5.14


class Law(NamedTuple):
    """stress(w, f_t, G_F) -> (sigma, dsigma/dw); work(w, f_t, G_F) -> int_0^w sigma; w_c(f_t, G_F)."""
    stress: Callable[[np.ndarray, float, float], tuple[np.ndarray, np.ndarray]]
    work: Callable[[np.ndarray, float, float], np.ndarray]
    w_c: Callable[[float, float], float]
    source: str


def _piecewise_linear(w: np.ndarray, f_t: float, ws: tuple[float, ...], ss: tuple[float, ...]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """sigma, tangent and work of the polyline through (ws[k], f_t ss[k]), zero beyond its last point."""
    w = np.asarray(w, dtype=float)
    sig, tan, work = np.zeros_like(w), np.zeros_like(w), np.zeros_like(w)
    for (w0, w1), (s0, s1) in zip(zip(ws[:-1], ws[1:]), zip(ss[:-1], ss[1:])):
        slope = f_t * (s1 - s0) / (w1 - w0)
        on = (w >= w0) & (w < w1)
        sig = np.where(on, f_t * s0 + slope * (w - w0), sig)
        tan = np.where(on, slope, tan)
        part = np.clip(w - w0, 0.0, w1 - w0)
        work = work + f_t * s0 * part + 0.5 * slope * part ** 2
    return sig, tan, work


def _polyline(fractions: tuple[float, ...], ss: tuple[float, ...]) -> tuple[Callable, Callable, Callable]:
    """A piecewise-linear law with corners at w = fractions[k] G_F / f_t and sigma = ss[k] f_t."""
    def corners(f_t: float, G_F: float) -> tuple[float, ...]:
        return tuple(k * G_F / f_t for k in fractions)

    def stress(w, f_t, G_F):
        return _piecewise_linear(w, f_t, corners(f_t, G_F), ss)[:2]

    def work(w, f_t, G_F):
        return _piecewise_linear(w, f_t, corners(f_t, G_F), ss)[2]

    return stress, work, lambda f_t, G_F: fractions[-1] * G_F / f_t


def _exp_stress(w, f_t, G_F):
    s = f_t * np.exp(-f_t * np.asarray(w, dtype=float) / G_F)
    return s, -f_t / G_F * s


def _exp_work(w, f_t, G_F):
    return G_F * (1.0 - np.exp(-f_t * np.asarray(w, dtype=float) / G_F))


def _chr_stress(w, f_t, G_F):
    wc = CHR_WC * G_F / f_t
    x = np.asarray(w, dtype=float) / wc
    e, tail = np.exp(-C2 * x), (1.0 + C1 ** 3) * np.exp(-C2)
    s = (1.0 + (C1 * x) ** 3) * e - x * tail
    ds = (3.0 * C1 ** 3 * x ** 2 - C2 * (1.0 + (C1 * x) ** 3)) * e - tail
    inside = x < 1.0
    return np.where(inside, f_t * s, 0.0), np.where(inside, f_t * ds / wc, 0.0)


def _gamma_part(n: int, c: float, X: np.ndarray) -> np.ndarray:
    """int_0^X x^n exp(-c x) dx = n! / c^(n+1) [1 - exp(-c X) sum_k<=n (c X)^k / k!]."""
    s = sum((c * X) ** k / factorial(k) for k in range(n + 1))
    return factorial(n) / c ** (n + 1) * (1.0 - np.exp(-c * X) * s)


def _chr_work(w, f_t, G_F):
    wc = CHR_WC * G_F / f_t
    X = np.clip(np.asarray(w, dtype=float) / wc, 0.0, 1.0)
    unit = (_gamma_part(0, C2, X) + C1 ** 3 * _gamma_part(3, C2, X)
            - 0.5 * X ** 2 * (1.0 + C1 ** 3) * np.exp(-C2))
    return f_t * wc * unit


LAWS: dict[str, Law] = {
    "linear": Law(*_polyline((0.0, 2.0), (1.0, 0.0)), source="Hillerborg, Modeer & Petersson (1976)"),
    "exponential": Law(_exp_stress, _exp_work, lambda f_t, G_F: np.inf,
                       source="Bazant & Planas (1998)"),
    "bilinear": Law(*_polyline((0.0, 1.0, 5.0), (1.0, 0.2, 0.0)), source="fib Model Code 2010, 5.1.5.2"),
    "petersson1981": Law(*_polyline((0.0, 0.8, 3.6), (1.0, 1.0 / 3.0, 0.0)), source="Petersson (1981)"),
    "cornelissen": Law(_chr_stress, _chr_work, lambda f_t, G_F: CHR_WC * G_F / f_t,
                   source="Cornelissen, Hordijk & Reinhardt (1986)"),
}


def chr_unit_energy() -> float:
    """int_0^1 sigma / f_t dx of the CHR curve, closed form (1 / 5.14 to the paper's rounding)."""
    return float(_gamma_part(0, C2, np.array(1.0)) + C1 ** 3 * _gamma_part(3, C2, np.array(1.0))
                 - 0.5 * (1.0 + C1 ** 3) * np.exp(-C2))
