"""The cohesive-crack reference of a notched beam (Hillerborg's fictitious crack), quasi-static.

`load_cmod(scene, law, h)` gives the load-CMOD curve (N, m) of the scene's beam; `run` also the summary.
`laws` holds the traction-separation laws, `beam` reads the scene, `model` meshes and condenses,
`interface` the traction with its history, `newton` the path following, `__main__` the command line.
Not a time-stepping solver of the registry.
"""
from __future__ import annotations

import time

import pandas as pd
from threadpoolctl import threadpool_limits

from particle.core.scene import Scene

from .beam import read_beam
from .model import build
from .newton import trace

DEFAULT_STEPS = 400


def run(scene: Scene, law: str | None = None, h: float | None = None, element: str = "quad2",
        cmod_max: float | None = None, steps: int = DEFAULT_STEPS) -> tuple[pd.DataFrame, dict]:
    """(curve, summary) of the scene's beam; h defaults to the body spacing, cmod_max to 10 G_F / f_t."""
    start = time.perf_counter()
    beam = read_beam(scene, law)
    with threadpool_limits(1, user_api="blas"):     # many small dense solves: threads only contend (about 100x)
        curve, summary = trace(build(beam, h or scene.spacing, element), cmod_max or 10.0 * beam.G_F / beam.f_t,
                               steps)
    summary["run_time_s"] = time.perf_counter() - start
    return curve, summary


def load_cmod(scene: Scene, law: str | None = None, h: float | None = None, **kw) -> pd.DataFrame:
    """The load-CMOD curve (columns newton.COLUMNS, SI), the summary in `.attrs['summary']`."""
    curve, summary = run(scene, law, h, **kw)
    curve.attrs["summary"] = summary
    return curve
