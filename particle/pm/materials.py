"""Spring laws: the names the rest of the particle method imports from the registry `particle.pm.laws`
(one module per law there; adding a law touches only its module and its test)."""
from __future__ import annotations

from .laws import LAWS, SOFTENING_COLUMN, STRENGTH_COLUMNS, Law, UnknownLaw, get, law_of, pair_params
from .laws.concrete import concrete_stress
from .laws.elastic import elastic_stress
from .laws.plastic import plastic_stress

ELASTIC = "elastic"         # the law of an elastic analysis and of the stable time step

__all__ = ["LAWS", "SOFTENING_COLUMN", "STRENGTH_COLUMNS", "Law", "UnknownLaw", "get", "law_of", "pair_params",
           "ELASTIC", "elastic_stress", "plastic_stress", "concrete_stress"]
