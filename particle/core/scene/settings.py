"""Validation of the `solver` and `output` tables (one record each)."""
from __future__ import annotations

from . import schema as S
from .types import BETA_RANGE, BOUNDARY, KINEMATICS, METHODS, WEIGHTS, Output, Solver


def _solver(d: dict) -> Solver:
    p = "solver"
    S.keys(d, Solver.__dataclass_fields__, p)
    dt = S.number(d, "dt", p, None, lo=0.0, lo_open=True)
    return Solver(
        method=S.choice(d, "method", p, METHODS, "pm"),
        beta=S.number(d, "beta", p, 1.0, lo=BETA_RANGE[0], hi=BETA_RANGE[1]),
        weight=S.choice(d, "weight", p, WEIGHTS, "paper"),
        radius_factor=S.number(d, "radius_factor", p, 1.0, lo=1.0, hi=2.0),
        boundary=S.choice(d, "boundary", p, BOUNDARY, "ghost"),
        shear_factor=S.number(d, "shear_factor", p, 1.0, lo=0.0, hi=4.0),
        kinematics=S.choice(d, "kinematics", p, KINEMATICS, "small"),
        elastic=S.boolean(d, "elastic", p, False),
        safety=S.number(d, "safety", p, 0.8, lo=0.0, hi=1.0, lo_open=True),
        t_end=S.number(d, "t_end", p, lo=0.0, lo_open=True),
        dt=dt,
        fem_element=S.choice(d, "fem_element", p, ("quad2", "quad1", "hex2", "hex1"), "quad2"),
        fem_refine=S.number(d, "fem_refine", p, 1, lo=1, hi=16, integer=True),
        mass_scaling=S.number(d, "mass_scaling", p, 1.0, lo=1.0),
    )


def _output(d: dict) -> Output:
    p = "output"
    S.keys(d, Output.__dataclass_fields__, p)
    out = Output(
        history_every=S.number(d, "history_every", p, 1, lo=1, integer=True),
        frames_every=S.number(d, "frames_every", p, 0, lo=0, integer=True),
        checkpoint_every=S.number(d, "checkpoint_every", p, 0, lo=0, integer=True),
        progress_every=S.number(d, "progress_every", p, 5.0, lo=0.0),
        history_dt=S.number(d, "history_dt", p, 0.0, lo=0.0),
        frames_dt=S.number(d, "frames_dt", p, 0.0, lo=0.0),
    )
    for what, steps_default in (("history", 1), ("frames", 0)):
        every, dt = getattr(out, f"{what}_every"), getattr(out, f"{what}_dt")
        if dt > 0 and every != steps_default:
            raise S.SceneError(f"{p}.{what}_dt", dt, f"conflicts with {p}.{what}_every = {every}: give the "
                               f"interval in seconds or in steps, not both (allowed: {what}_every = {steps_default})")
    return out
