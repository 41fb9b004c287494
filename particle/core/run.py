"""The front door of a run, for every solver: scene -> (checked, locked output folder) -> the
registered solver (`particle.core.solvers`) -> history.csv, summary.json, frames."""
from __future__ import annotations

from pathlib import Path

from . import solvers
from .driver import Result
from .outdir import claim, fail, marker_id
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
    (`outdir.claim`) and written only once the set-up has passed (`outdir.begin`, in the driver): an
    error or a signal during set-up leaves it as it was; a run that began and then ends on an error is
    marked `failed` with the reason (`interrupted` for a signal)."""
    check_threads(threads)
    solvers.check(scene, threads, resume)
    if out_dir is None:
        if resume:
            raise SceneError("--resume", None, "needs an output folder holding a checkpoint")
        return solvers.simulate(scene, None, progress, resume, threads)
    field = "--resume" if resume else "--out"
    with claim(out_dir, resume, field) as out, setup_signals():
        before = marker_id(out)
        try:
            return solvers.simulate(scene, Path(out), progress, resume, threads)
        except BaseException as exc:
            if marker_id(out) != before:            # the run had begun writing: say how it ended
                status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
                fail(out, {"status": status, "reason": _reason(exc), "scene": scene.title,
                           "scene_digest": scene.digest()})
            raise


def _reason(exc: BaseException) -> str:
    """One line naming the cause of a run's end (the file, for an OSError)."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted by a signal"
    if isinstance(exc, OSError) and exc.filename:
        return f"file '{exc.filename}': {exc.strerror or exc}"
    return f"{type(exc).__name__}: {exc}".replace("\n", " ")
