"""particle-vv: the particle method, its DEM variant, and the solver-neutral core every solver uses.

Layers (imports run downwards only; `tests/test_layers.py` parses every import; docs/architecture.md):

1. `particle.core`: the scene and its schema, the shared time loop, writers, output folder, checkpoints,
   signals, energy bookkeeping, resources, capability tables, the solver registry, the front door `run`
   and the command line. It imports nothing else of the project (solvers are found by name at run time).
2. the solvers: `particle.pm` (the particle method and DEM) and `reference_fem` (the explicit FEM
   reference). Each imports only the core, never the other solver.
3. `particle.analytic`: the independent references (the beam's series solutions, the residual
   displacement, the lattice-equivalent beam), which may read the particle lattice but no solver reads them.
4. `studies` (the engine, the studies, the benchmark) and `tests`, which may import anything.
"""
