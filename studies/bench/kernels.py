"""Bond-kernel throughput: the structured and bond-list kernels on square blocks against the machine's
memory bandwidth (STREAM triad, same run), bytes per bond with a bytes-moved model; CPU time beside
wall time (`clock`)."""
from __future__ import annotations

import time

import numba as nb
import numpy as np
import pandas as pd

from particle.core.output import peak_memory_mb
from particle.core.scene import parse_scene
from particle.pm.model import idle_step_args, build_model
from .clock import REPEATS, clocks, interleaved, load_average, median, since

LARGE = 90_000          # "1e5 particles or more": the 316 x 316 block holds 99856
MATERIALS = {
    "elastic": {"model": "elastic", "E": 2e11, "nu": 0.3, "density": 7850.0},
    "elastoplastic": {"model": "elastoplastic", "E": 2e11, "nu": 0.3, "density": 7850.0, "yield_stress": 3e8},
    "softening": {"model": "concrete", "E": 2e10, "nu": 0.2, "density": 2500.0, "tensile_strength": 2e6,
                  "compressive_strength": 2e7, "softening_modulus": 1e8},
}


@nb.njit(cache=True, parallel=True)
def _triad(a, b, c, s):
    for i in nb.prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


def stream_triad(n: int = 20_000_000, repeats: int = REPEATS, threads: tuple[int, ...] | None = None
                 ) -> dict[int, dict[str, float]]:
    """STREAM triad a = b + s c on the thread counts `threads` (default 1 and 2, 1 alone where numba has
    one), alternately (`repeats` rounds): per thread count the bandwidth [GB/s] counting 3 x 8 bytes per
    element, medians, per second of wall time (`wall_GBps`) and per second of CPU time (`cpu_GBps`: thread
    time on 1 thread, process time of both on 2; the unit of `kernel_rate`'s rates)."""
    a, b, c = np.zeros(n), np.random.rand(n), np.random.rand(n)
    counts = threads or ((1, 2) if nb.config.NUMBA_NUM_THREADS >= 2 else (1,))
    for k in counts:
        nb.set_num_threads(k)
        _triad(a, b, c, 3.0)

    def one(threads: int) -> tuple[float, float]:
        nb.set_num_threads(threads)
        t, cpu = time.perf_counter(), _cpu(threads)
        _triad(a, b, c, 3.0)
        return time.perf_counter() - t, _cpu(threads) - cpu
    times = interleaved({k: (k,) for k in counts}, one, repeats)
    nb.set_num_threads(1)
    return {k: {"wall_GBps": 24.0 * n / median([w for w, _ in v]) / 1e9,
                "cpu_GBps": 24.0 * n / median([c for _, c in v]) / 1e9} for k, v in times.items()}


def _cpu(threads: int) -> float:
    """CPU time [s]: this thread's on one thread (numba's idle pool cannot add to it), else the process's."""
    return time.thread_time() if threads == 1 else time.process_time()


def block(n_particles: int, material: str, beta: float | None = None) -> dict:
    """A square block of about n particles, pulled at its top edge (so inelastic springs do work); `beta`
    the solver's (None: the scene default)."""
    side = max(2, int(round(np.sqrt(n_particles))))
    D = 0.01
    return {"materials": {"m": MATERIALS[material]},
            "bodies": {"b": {"size": [side * D, side * D], "spacing": D, "thickness": 0.01, "material": "m"}},
            "solver": {"t_end": 1.0, **({"beta": float(beta)} if beta is not None else {})}}


KERNELS = ("structured", "bond_list")
STENCIL_KERNELS = ("generated", "structured", "bond_list")     # the series of `stencil_rates`
DEFAULT_SERIES = (("elastic", 1.0), ("elastic", 4.0), ("elastoplastic", 1.0), ("softening", 1.0))  # (material,
# beta) of the per-stencil series the full run times: the generated kernels, the default, at the targets


def layout_bytes(model) -> dict[str, float]:
    """Bytes per bond of the kernel in use (`model.kernel`) for one step without stored stresses:
    `model` = model data read (bond-list arrays, or slot codes, bond indices where a law has state,
    per-site c and per-offset constants; the generated kernels: c and the site mask, or with state per
    half-stencil slot its code and bond index, 5 B), `state` = spring state read and written back,
    `scratch` = written and read again in the step (the structured two-pass force buffer, the bond
    list's cross-chunk scatter buffer; for a step without stored stresses), `particle` = U read and F
    read and written (72 B a particle; the structured gather form also copies U into rows, +48 B), all
    over the bonds of the model."""
    nb_ = max(model.bonds.n, 1)
    n = model.particles.n
    state = sum(g.st.nbytes for g in model.groups)
    scratch = 0.0
    particle = 72.0 * n
    if model.kernel == "generated":
        data = sum(8.0 * n + (5.0 * model.grid.half * n if g.law.n_state else 8.0 * n) for g in model.groups)
    elif model.kernel == "structured":
        from particle.pm.grid import model_bytes_per_bond
        data = sum(model_bytes_per_bond(model.grid, gg, g.n, g.law.n_state) * g.n
                   for g, gg in zip(model.groups, model.grid_groups))
        scratch = sum(24.0 * model.grid.half * model.grid.sites for g in model.groups if g.law.n_state)
        particle += (48.0 if any(g.law.n_state == 0 for g in model.groups) else 0.0) * n
    else:
        data = sum(sum(a.nbytes for a in g.arrays.values()) + g.par.nbytes for g in model.groups)
        scratch = sum(g.cross.nbytes for g in model.groups)
    return {"model": data / nb_, "state": state / nb_, "scratch": scratch / nb_, "particle": particle / nb_}


def _stretched(model, material: str) -> np.ndarray:
    """The benchmark's displacement field: a uniaxial stretch (plastic / softening springs work) and a ripple."""
    x = model.particles.x
    U = np.zeros((model.particles.n, 3))
    U[:, 1] = {"elastic": 1e-4, "elastoplastic": 3e-3, "softening": 3e-4}[material] * (x[:, 1] - x[:, 1].min())
    U[:, 0] = 1e-5 * np.sin(x[:, 0] * 300.0)
    return U


def stencil_rates(n_particles: int, beta: float, repeats: int = REPEATS, material: str = "elastic") -> list[dict]:
    """One force call without stored stresses (the steps that record nothing) of a block of `material`,
    on one thread, by each kernel of STENCIL_KERNELS on the same model and field, called in turn
    (`interleaved`: a drift of the machine's load reaches every kernel alike) after one untimed round
    (compilation, first touch); a law with state starts every call from the virgin state (reset before
    the call, outside the timing: every call yields where the field strains past the yield or the
    peak). Per kernel the medians over `repeats` rounds of thread CPU time and wall time, the rates in
    bond updates per CPU-second and per wall second, the bytes-moved model and the load average before
    and after."""
    model = build_model(parse_scene(block(n_particles, material, beta)))
    U = _stretched(model, material)
    F = np.zeros_like(U)
    g = model.groups[0]
    idle = idle_step_args(F, 0.0)
    calls, traffic, offsets = {}, {}, 0
    for kind in STENCIL_KERNELS:
        model.use_kernel(kind)
        assert model.kernel == kind, (kind, model.choices)
        run, args = model.force_kernel(0, g, False, False)
        calls[kind] = (run, args)
        offsets = len(model.grid.shift) if model.grid is not None else offsets
        traffic[kind] = _moved(**layout_bytes(model))

    def timed(kind: str) -> tuple[float, float]:
        run, args = calls[kind]
        F.fill(0.0)
        g.st.fill(0.0)
        t, cpu = time.perf_counter(), time.thread_time()
        run(0, 0, U, *idle, *args, model.area, g.par, g.st, g.sn, g.tau)
        return time.perf_counter() - t, time.thread_time() - cpu
    cases = {k: (k,) for k in STENCIL_KERNELS}
    interleaved(cases, timed, 1)
    before = load_average()
    times = interleaved(cases, timed, max(repeats, REPEATS))
    after = load_average()
    rows = []
    for kind, v in times.items():
        wall, cpu = median([w for w, _ in v]), median([c for _, c in v])
        rows.append({"kernel": kind, "material": material, "beta": beta, "offsets": offsets,
                     "particles": model.particles.n, "bonds": model.bonds.n, "repeats": len(v),
                     "us_per_call": 1e6 * cpu, "us_per_call_wall": 1e6 * wall,
                     "bond_updates_per_s": model.bonds.n / cpu, "bond_updates_per_wall_s": model.bonds.n / wall,
                     "bytes_moved_per_bond": traffic[kind], "load_before": " ".join(before),
                     "load_after": " ".join(after)})
    return rows


def kernel_rate(n_particles: int, material: str, repeats: int, kernel: str = "structured") -> list[dict]:
    """Bond-kernel time of one force call on a stretched block with `kernel` ("structured" or
    "bond_list"), on 1 and 2 threads alternately (so that drift of the machine hits both alike): medians
    over `repeats` of the CPU time (`_cpu`) and of the wall time, for the steps without records (stresses
    not stored) and for recorded steps; rates in CPU time (`bond_updates_per_s`; on 2 threads per
    CPU-second of both threads) and in wall time; the speed-up is the median of the paired wall-time
    ratios (it needs a quiet machine). A law with state starts every call from the virgin state (reset outside
    the timing). Bytes per bond from `layout_bytes`."""
    start = clocks()
    model = build_model(parse_scene(block(n_particles, material)))
    model.use_kernel(kernel)
    setup_wall, setup_cpu = since(start)
    n = model.particles.n
    U = _stretched(model, material)
    F = np.zeros_like(U)

    def timed(threads: int, store: bool) -> tuple[float, float]:
        model.set_threads(threads)
        F.fill(0.0)
        for g in model.groups:                  # every call from the virgin state, as in `stencil_rates`
            g.st.fill(0.0)
        t, cpu = time.perf_counter(), _cpu(threads)
        model.internal_forces(U, F, store=store)
        return time.perf_counter() - t, _cpu(threads) - cpu
    cases = {(th, st): (th, st) for th in (1, 2) for st in (False, True)}
    interleaved(cases, timed, 1)                            # compile and warm every path
    times = interleaved(cases, timed, max(repeats, REPEATS))
    model.set_threads(1)
    wall = {k: np.array([w for w, _ in v]) for k, v in times.items()}
    cpu = {k: np.array([c for _, c in v]) for k, v in times.items()}
    ratio = float(np.median(wall[1, False] / wall[2, False]))
    size = layout_bytes(model)
    rows = []
    for threads in (1, 2):
        per_step, per_wall = median(cpu[threads, False]), median(wall[threads, False])
        rows.append({"kernel": model.kernel, "material": material, "threads": threads, "particles": n,
                     "bonds": model.bonds.n, "setup_s": setup_cpu, "setup_wall_s": setup_wall,
                     "us_per_step": 1e6 * per_step, "us_per_step_wall": 1e6 * per_wall,
                     "us_per_recorded_step": 1e6 * median(cpu[threads, True]),
                     "us_per_recorded_step_wall": 1e6 * median(wall[threads, True]),
                     "bond_updates_per_s": model.bonds.n / per_step,
                     "bond_updates_per_wall_s": model.bonds.n / per_wall,
                     "speedup_2_threads": ratio if threads == 2 else 1.0, "repeats": len(cpu[threads, False]),
                     "bytes_per_bond": size["model"], "state_bytes_per_bond": size["state"],
                     "scratch_bytes_per_bond": size["scratch"], "particle_bytes_per_bond": size["particle"],
                     "peak_rss_mb": peak_memory_mb()})
    return rows


def bytes_moved(df: pd.DataFrame) -> pd.Series:
    """DRAM traffic model of one bond update [B], each array touched once per call: model data read,
    state read and written back, scratch written and read back, the particles' share."""
    return _moved(df["bytes_per_bond"], df["state_bytes_per_bond"], df["scratch_bytes_per_bond"],
                  df["particle_bytes_per_bond"])


def _moved(model, state, scratch, particle):
    """Bytes moved per bond from the parts of `layout_bytes` (numbers or columns alike)."""
    return model + 2 * state + 2 * scratch + particle
