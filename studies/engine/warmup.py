"""Kernel warm-up before a sweep: each compiled kernel the uncached cases need, compiled once, spread over
the executor's workers."""
from __future__ import annotations

import sys
import time
from typing import Callable, Sequence

from particle.core.scene import parse_scene
from .cases import Case, cache_key, code_version, runs_root
from .executors import _short_run

KERNEL_FIELDS = ("solver.method", "solver.kinematics", "solver.elastic", ".model", ".softening",
                 ".hardening_modulus", ".rate")          # overrides that change which kernels a run compiles


def compile_kernels(raws: list[dict]) -> str:
    """Worker: a few steps of each resolved scene, in order, without output, so that their kernels are
    compiled (or loaded) and on numba's disk cache for the runs after; returns "ready" or the errors as
    text (a scene's own exception might not survive the way back to the parent process)."""
    failed = []
    for raw in raws:
        try:
            _short_run(raw, 2e-5)
        except Exception as exc:                # its cases run (and report) the same error
            failed.append(f"{raw.get('title', '?')}: {type(exc).__name__}: {exc}")
    return f"failed ({'; '.join(failed)}); its cases compile it" if failed else "ready"


def _inelastic_laws(kernels: frozenset) -> list[str]:
    """The laws other than elastic that a set of kernels compiles (those of a multi-group loop included)."""
    laws = [law for path, what, *_ in kernels for law in ([k[0] for k in what] if path == "multistep" else [what])]
    return [law for law in laws if law != "elastic"]


def _compile_weight(kernels: frozenset) -> int:
    """A rough rank of a set of kernels by compile time: 1 + the state columns of each inelastic law in it."""
    from particle.pm.laws import LAWS
    return sum(1 + LAWS[law].n_state for law in _inelastic_laws(kernels))


def _sharing(kinds: list, needs: dict) -> list[list]:
    """The kinds in groups that share an inelastic law (one worker compiles a law's bond forces once,
    `kernels.group_forces`, for every kernel of it: the tension plate's concrete kernel and the RC
    beam's multi-group loop), each group lightest first, the heaviest groups first."""
    groups: list[list] = []
    for kind in kinds:
        laws = set(_inelastic_laws(needs[kind]))
        joined = [g for g in groups if laws & {law for k in g for law in _inelastic_laws(needs[k])}]
        merged = [k for g in joined for k in g] + [kind]
        groups = [g for g in groups if g not in joined] + [merged]
    weight = lambda k: _compile_weight(needs[k])
    return sorted((sorted(g, key=weight) for g in groups), key=lambda g: -sum(map(weight, g)))


def warm_kernels(cases: Sequence[Case], executor, log: Callable[[str], None] | None = None) -> None:
    """Compile the particle method's kernels that the uncached cases need, each once and spread over the
    executor's workers (two workers would otherwise compile the same kernels side by side, half a minute
    each for the concrete laws on a fresh machine): one short run per scene whose set of compiled
    kernels (`Model.compiled_kernels`) brings kernels no earlier pick compiles, the runs that share an
    inelastic law in one task (`_sharing`), the heaviest tasks first; FEM cases need none. Candidates:
    the first case per scene file and set of overrides that change the laws or kinematics (`KERNEL_FIELDS`)."""
    from particle.pm.model import build_model
    log = log or (lambda s: print(s, flush=True))
    version, cache = code_version("pm"), runs_root() / "cache"
    picks: dict[tuple, dict] = {}
    for case in cases:
        raw = case.raw()
        if raw.get("solver", {}).get("method", "pm") == "fem":
            continue
        if (cache / cache_key(parse_scene(raw), version) / "case.json").is_file():
            continue
        kind = (case.scene, tuple(o for o in case.overrides if any(f in o.split("=")[0] for f in KERNEL_FIELDS)))
        picks.setdefault(kind, raw)               # the first such case, whole (its overrides may depend on each other)
    needs = {}
    for kind, raw in picks.items():
        try:
            needs[kind] = build_model(parse_scene(raw)).compiled_kernels()
        except Exception:                          # its cases report the error; compiling it tells nothing
            continue
    kinds, covered = [], set()
    for kind in sorted(needs, key=lambda k: -len(needs[k])):
        if needs[kind] - covered:
            kinds.append(kind)
            covered |= needs[kind]
    groups = _sharing(kinds, needs)
    if not groups:
        return
    tasks = [(f"compile-{k}", compile_kernels, ([picks[kind] for kind in g],)) for k, g in enumerate(groups)]
    t0 = time.perf_counter()
    for done, (i, out) in enumerate(executor.map(tasks), 1):
        what = " + ".join(f"{scene} {' '.join(over) or '(as shipped)'}" for scene, over in groups[i])
        note = f"failed ({type(out).__name__}: {out}); its cases compile it" if isinstance(out, BaseException) else out
        log(f"[kernels {done}/{len(tasks)}] {what}: {note} (elapsed {time.perf_counter() - t0:.0f} s)")


def warn(msg: str) -> None:
    print(f"note: {msg}", file=sys.stderr, flush=True)
