"""The particle method (MPS for solids) and its DEM variant: lattice, bonds and weights, the model
builder, the compiled kernels (bond list and structured lattice) and spring laws, effective moduli, the
stable time step, the integrator, probes and frames, and the solver the registry runs (`solver.py`).
Imports only `particle.core`."""
