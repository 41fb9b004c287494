"""Study cases: a scene file plus overrides, its result, its cache key, and where runs and reports go.

A `Case` is a scene file plus overrides. Its cache key hashes the resolved scene (`Scene.digest()`)
and the code version of its solver (the sources of the packages its run imports: `particle/`, and
`reference_fem/` for the FEM, `solver_packages`), so a change to one solver keeps the other's runs; a cached case is
`runs/cache/<key>/` holding `history.csv`, `summary.json` and `case.json`. Workers only compute and
return arrays; the calling process writes the cache, so a remote Dask worker needs no shared disk.
"""
from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import pandas as pd

from particle.core.scene import Scene, apply_overrides

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "studies" / "scenes"


class Skipped(Exception):
    """A study (or case) that cannot run here; the message says why."""


def reports_root() -> Path:
    """Where reports go: $STUDIES_REPORTS or <repo>/reports."""
    return Path(os.environ.get("STUDIES_REPORTS", ROOT / "reports"))


def runs_root() -> Path:
    """Cache (runs/cache) and ParaView frames (runs/<study>/<case>): $STUDIES_RUNS or <repo>/runs."""
    return Path(os.environ.get("STUDIES_RUNS", ROOT / "runs"))


def require_scene(name: str) -> Path:
    """Path of studies/scenes/<name>; `Skipped` if the file does not exist (yet)."""
    path = SCENES / name
    if not path.is_file():
        raise Skipped(f"scene {path.relative_to(ROOT)} is missing")
    return path


@dataclass(frozen=True)
class Case:
    """One run of a sweep. `meta` holds the labels a study tabulates (N, beta, ...)."""
    name: str
    scene: str
    overrides: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict, compare=False)
    optional: bool = False        # failure (e.g. FEM not available) skips the case with a message
    frames: bool = False          # representative run: also write frames.pvd under runs/<study>/<name>

    def raw(self) -> dict:
        """The scene dictionary after overrides."""
        return apply_overrides(tomllib.loads((SCENES / self.scene).read_text()), self.overrides)

    def command(self, out: str) -> str:
        """The `particle run` command line that reproduces this case."""
        sets = " ".join(f"--set '{o}'" for o in self.overrides)
        return f"particle run studies/scenes/{self.scene} --out {out} {sets}".rstrip()


@dataclass
class CaseResult:
    case: Case
    scene: Scene
    history: pd.DataFrame
    summary: dict
    key: str
    side_by_side: int = 1       # isolated timing: cases that ran at once, each in its own fresh process

    @property
    def complete(self) -> bool:
        return self.summary.get("status") == "complete"

    @property
    def cost_s(self) -> float:
        """The whole run [s] (`run_cost_s`)."""
        return run_cost_s(self.summary)


def run_cost_s(summary: dict) -> float:
    """The whole run [s]: `wall_time_s`, set-up + time loop + finish, alike for every solver
    (`particle.core.timing`)."""
    return float(summary["wall_time_s"])


Results = dict[str, CaseResult | None]


def solver_packages(method: str) -> tuple[str, ...]:
    """The repository packages a run of `method` imports: particle/ (the core, below every solver) and its
    solver's package (`particle.core.solvers.REGISTRY`, imported on first use, so a run imports no other
    solver: tests/test_layers.py)."""
    from particle.core.solvers import REGISTRY
    return tuple(dict.fromkeys(("particle", REGISTRY[method].split(".")[0])))


def code_version(method: str) -> str:
    """Hash of every source file of the packages a run of `method` imports (`solver_packages`)."""
    h = hashlib.sha256()
    for pkg in solver_packages(method):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def run_versions(results: Mapping[str, "CaseResult | None"]) -> str:
    """The code versions of the runs a report used (from their cache keys), as a sentence fragment."""
    vs = sorted({r.key.rsplit("-", 1)[-1] for r in results.values() if r is not None})
    return (f"code version{'s' if len(vs) > 1 else ''} {', '.join(vs)} (hash of the run's solver sources: "
            "particle/, and reference_fem/ for the FEM)")


def cache_key(scene: Scene, version: str) -> str:
    return f"{scene.digest()}-{version}"
