"""The scene: the single source of truth of a run, read from TOML, validated once, SI units.

- `schema`: typed readers that name the field they refuse (`SceneError`);
- `types`: the records (frozen dataclasses) and the values each field allows;
- `read`: TOML text and ``--set dotted.path=value`` overrides (value parsed as TOML) -> `parse_scene`;
- `materials`, `geometry`, `loads`, `probes`, `settings`, `rigid`: the validation of each table.

Every other module receives a `Scene` and never reads TOML or re-validates. This package's names are
imported from here (`from particle.core.scene import Scene, load_scene`).
"""
from .read import apply_overrides, load_scene, parse_scene
from .schema import SceneError
from .types import (
    BETA_RANGE, BOUNDARY, COMPOSITE_KEYS, DERIVED, EDGES, ENERGY_TERMS, KINEMATICS, MATERIAL_CHOICES, MATERIAL_MODELS,
    MATERIAL_TABLES, METHODS, NAMED_TABLES, PROBE_KINDS, PROBE_NAME, RATE_KINDS, RESERVED_COLUMNS, RIGID_MOTIONS,
    RIGID_SHAPES, SOFTENING, SUPPORT_KINDS, WEIGHTS, Body, History, InitialVelocity, Load, Material, Notch, Output,
    Probe, Rigid, Scene, Selection, Solver, Support, Symmetry, Weaken,
)
