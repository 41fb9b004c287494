"""particle-vv: the particle method, its DEM variant, and the solver-neutral core every solver uses.

Layers (imports run downwards only; `tests/test_layers.py` parses them):

1. the core, `CORE` below: scene and schema, writers, output folder and lock, checkpoint container,
   the shared time loop (`driver`), signals, energy bookkeeping, capability tables, the solver
   registry, the front door `run`, and solver-neutral helpers (ramp, line crossing, the beam's series
   solutions and the residual-displacement definition). A core module imports only core modules.
2. the solvers: the particle method and DEM (every other module of `particle/`, registered by
   `solver_pm`) and the FEM reference (`reference_fem/`, which imports only the core of `particle/`).
3. the command line (`particle.cli`) and the studies (`studies/`), which may import anything.
"""

CORE = ("schema", "scene", "output", "outdir", "checkpoint", "driver", "signals", "energy", "capabilities",
        "solvers", "run", "ramp", "crossing", "series", "residual", "resources")
