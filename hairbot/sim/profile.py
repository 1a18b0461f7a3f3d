"""Per-kernel time of one solver step, for the benchmarks and profilers in tools/."""

from __future__ import annotations

import time
from collections import defaultdict

import warp as wp

from hairbot.sim import contacts
from hairbot.sim.launch import launch_step
from hairbot.sim.solver import HairSolver


def kernel_times(solver: HairSolver, steps: int = 2) -> dict[str, float]:
    """ms per step spent in each kernel over `steps` steps (the solver advances by them, comb held): CUDA
    activity timing on a GPU; on the CPU, whose launches are synchronous, wall time around every launch and
    the contact grid's sort. Largest first."""
    return (_cuda_kernel_times if solver.device.is_cuda else _cpu_kernel_times)(solver, steps)


def _cuda_kernel_times(solver: HairSolver, steps: int) -> dict[str, float]:
    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
    for _ in range(steps):
        launch_step(solver)
    results = wp.timing_end()
    totals: dict[str, float] = defaultdict(float)
    for r in results:
        # A kernel built by a factory (solve_strands) is named after it: "<factory>__locals__<kernel>_<hash>".
        name = r.name.split("_cuda_kernel")[0].replace("forward", "").strip("_").split("__locals__")[-1]
        totals[name] += r.elapsed / steps
    return dict(sorted(totals.items(), key=lambda kv: -kv[1]))


def _cpu_kernel_times(solver: HairSolver, steps: int) -> dict[str, float]:
    totals: dict[str, float] = defaultdict(float)
    launch, sort = wp.launch, wp.utils.radix_sort_pairs

    def timed_launch(kernel, *args, **kwargs):
        start = time.perf_counter()
        launch(kernel, *args, **kwargs)
        totals[kernel.key.split("__locals__")[-1]] += (time.perf_counter() - start) * 1e3 / steps

    def timed_sort(*args, **kwargs):
        start = time.perf_counter()
        sort(*args, **kwargs)
        totals["radix_sort_pairs"] += (time.perf_counter() - start) * 1e3 / steps

    wp.launch, wp.utils.radix_sort_pairs = timed_launch, timed_sort
    try:
        for _ in range(steps):
            launch_step(solver)
    finally:
        wp.launch, wp.utils.radix_sort_pairs = launch, sort
    return dict(sorted(totals.items(), key=lambda kv: -kv[1]))


def query_fraction(solver: HairSolver) -> float:
    """Share of the contact particles that looked for partners in the last substep (the contact pass's work)."""
    grid = solver.contact_grid
    return float(grid.sorted.query_count.numpy()[0]) / grid.count if grid else 0.0


def moving_fraction(solver: HairSolver) -> float:
    """Share of the particles of the running (not paused) worlds that moved in the last substep: those query
    the contact grid, and their strands are solved."""
    speed = solver.particle_speeds()
    running = speed[~solver.paused_worlds()]
    return float((running * solver.config.substep_dt > contacts.MOVING_M).mean()) if running.size else 0.0
