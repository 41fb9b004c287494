"""Test hook: deliberate model errors for mutation tests. The default is the identity; no scene
field reaches this table, only `perturbed` (a test) changes it.

    shear_modulus   factor on every spring's shear modulus G (model builder)
    moment_arm      arm of the shear force in a particle's moment, in units of r0 (kernel; 1/2 = the model)
    n0              factor on every particle's n0 (bonds: c = 2d / (factor n0))
    mass            factor on every particle's mass and rotary inertia (lattice)
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

IDENTITY = {"shear_modulus": 1.0, "moment_arm": 0.5, "n0": 1.0, "mass": 1.0}
PERTURBATION = dict(IDENTITY)


def factor(name: str) -> float:
    """The current value of one entry."""
    return PERTURBATION[name]


@contextmanager
def perturbed(**values: float) -> Iterator[None]:
    """Set entries of the table for the duration of a `with` block (models built inside it see them)."""
    unknown = set(values) - set(IDENTITY)
    if unknown:
        raise KeyError(f"unknown perturbation {sorted(unknown)}; known: {sorted(IDENTITY)}")
    old = dict(PERTURBATION)
    PERTURBATION.update(values)
    try:
        yield
    finally:
        PERTURBATION.clear()
        PERTURBATION.update(old)
