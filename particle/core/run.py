"""The front door of a run, for every solver: scene -> (checked, locked output folder) -> the
registered solver (`particle.core.solvers`) -> history.csv, summary.json, frames."""
from __future__ import annotations

from pathlib import Path

from . import solvers
from .driver import Result
from .outdir import claim
from .output import write_summary
from .scene import Scene, SceneError
from .signals import setup_signals

__all__ = ["Result", "check_threads", "simulate"]


def check_threads(threads: int) -> None:
    """Refuse a thread count outside 1 .. the cores numba sees (before any set-up)."""
    import numba
    top = numba.config.NUMBA_NUM_THREADS
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= top:
        raise SceneError("--threads", threads, f"must be an integer between 1 and {top} (the cores numba sees)")


def simulate(scene: Scene, out_dir: str | Path | None = None, progress: bool = True,
             resume: bool = False, threads: int = 1) -> Result:
    """Run a scene on its solver (PM, DEM or FEM). What the solver does not implement is refused first
    (its capability table). With `out_dir`: the folder is checked and locked before set-up
    (`outdir.claim`), marked `running`, cleared of a previous run's files (unless `resume`), and
    marked `interrupted` if a signal stops the set-up."""
    check_threads(threads)
    solvers.check(scene, threads, resume)
    if out_dir is None:
        if resume:
            raise SceneError("--resume", None, "needs an output folder holding a checkpoint")
        return solvers.simulate(scene, None, progress, resume, threads)
    field = "--resume" if resume else "--out"
    with claim(out_dir, resume, field) as out, setup_signals():
        try:
            return solvers.simulate(scene, Path(out), progress, resume, threads)
        except KeyboardInterrupt:
            write_summary(out / "summary.json", {"status": "interrupted", "scene": scene.title,
                                                 "reason": "interrupted by a signal before the time loop",
                                                 "scene_digest": scene.digest()})
            raise
