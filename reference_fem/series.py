"""Re-export of `particle.series` (the beam's series solutions are not FEM) for `studies/bench.py`,
which still imports them from here; every other importer uses `particle.series`."""
from particle.series import Beam, first_peak, midspan_response, timoshenko_modes  # noqa: F401
