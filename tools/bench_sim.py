"""Benchmark the Warp strand solver: steps/s, world-steps/s, particle-substep-iterations/s, per-kernel time.

    python tools/bench_sim.py --device cpu --preset cpu-small
    python tools/bench_sim.py --device cuda:0 --preset paper --worlds 1 8 32 --json out/bench_sim.json
    python tools/bench_sim.py --device cuda:0 --preset paper --worlds 32 --from-step 150 --sim '{"max_speed": 0}'

Each configuration runs the demo stroke; the timed steps start once the comb carries a load, so they measure
combing, not resting hair (the warm-up runs the stroke up to there), or at `--from-step K` if later: a dataset
rollout spends most of its steps with most of the hair moving (far more of it than when the comb first loads
it); rows report the moving share, the share of contact particles that query and the share of strands with
gravity (gravity scheduling cascades through dense hair: docs/perf-history.md, "The workload: how much of the
hair moves"); what a whole dataset rollout costs: `tools/profile_rollout.py`. On CUDA
it is timed with and without CUDA graph capture. Two steps are profiled per kernel (CUDA activity timing; on
the CPU, wall time per launch). "min DRAM GB/s" divides the least memory traffic a step must make (every
particle's state and rest data read and written once per substep) by the measured time: the distance to the
card's bandwidth shows how far from memory-bound the solver is.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import warp as wp

from hairbot.commands.args import add_demo_hair_arguments, sim_overrides
from hairbot.demos.sim_stroke import demo_hair, demo_stroke
from hairbot.sim import HairSolver, SimConfig, SolverOptions
from hairbot.sim.profile import kernel_times, moving_fraction, query_fraction
from hairbot.sim.rollout import tool_pose_at

BYTES_PER_PARTICLE_SUBSTEP = 2 * (12 + 12 + 12) + 4 * 4 + 3 * 8 + 2 * 24
"""Least traffic per particle and substep: x, v, x_start read+written; inv mass and three rest values read;
three multipliers written+read; contact record written+read. (The contact grid's sort comes on top.)"""


def make_solver(
    args: argparse.Namespace,
    worlds: int,
    use_graph: bool,
    lanes: int | None,
    sleep: bool,
    cells: int | None,
    threads: int | None,
    spacing: float | None,
    registers: int | None,
    split: bool,
) -> HairSolver:
    cfg = SimConfig.preset(args.preset).replace(**{**args.sim, "sleep_at_rest": sleep})
    if spacing is not None:
        cfg = cfg.replace(contact_spacing=spacing)
    if args.no_contacts:
        cfg = cfg.replace(inter_strand_contacts=False)
    hair = demo_hair(args.preset, args.style, args.strands, args.vertices)
    rest = np.repeat(hair.positions[None], worlds, axis=0)
    options = SolverOptions(
        use_graph=use_graph,
        lanes_per_strand=lanes,
        contact_cells_per_reach=cells,
        contact_threads=threads,
        solve_registers=registers,
        split_sweep=split,
    )
    return HairSolver(rest, cfg, twist_gap=hair.twist_gap, device=args.device, options=options)


def timed_steps(solver: HairSolver, steps: int, from_step: int = 0) -> tuple[float, int, int]:
    """Seconds per step with the comb in the hair, the step at which it first met the hair, and the first
    timed step: the warm-up (compile, graph capture) runs the stroke until the comb carries a load and to
    `from_step`, then `steps` are timed."""
    stroke = demo_stroke(solver.head)
    tip, axis, _ = tool_pose_at(stroke, 0.0)
    solver.set_tool(tip, axis, teleport=True)
    k = 0
    first_contact = None
    while k < max(3, from_step) or (first_contact is None and (k + 1) * solver.config.dt < stroke.duration_s):
        k += 1
        tip, axis, active = tool_pose_at(stroke, k * solver.config.dt)
        solver.set_tool(tip, axis, active=active)
        solver.step()
        if first_contact is None and np.linalg.norm(solver.tool_force(), axis=-1).max() > 0.0:
            first_contact = k
    if first_contact is None:
        raise SystemExit("the demo stroke never met the hair: nothing to time")
    wp.synchronize_device(solver.device)
    start = time.perf_counter()
    for j in range(steps):
        tip, axis, active = tool_pose_at(stroke, (k + 1 + j) * solver.config.dt)
        solver.set_tool(tip, axis, active=active)
        solver.step()
    wp.synchronize_device(solver.device)
    return (time.perf_counter() - start) / steps, first_contact, k + 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_demo_hair_arguments(parser)
    parser.add_argument("--worlds", type=int, nargs="+", default=[1])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument(
        "--from-step",
        type=int,
        default=0,
        help="time from this step of the demo stroke on (default: where the comb first loads the "
        "hair); e.g. 150 for hair that mostly moves, as in a dataset rollout",
    )
    parser.add_argument(
        "--lanes",
        type=int,
        nargs="+",
        default=[None],
        help="CUDA threads per strand to compare (default: the solver's choice)",
    )
    parser.add_argument(
        "--solve-registers",
        type=int,
        nargs="+",
        default=[0],
        help="caps on the strand solve's CUDA registers per thread to compare (0: the compiler's "
        "choice; SolverOptions.solve_registers)",
    )
    parser.add_argument("--no-contacts", action="store_true", help="turn inter-strand contacts off")
    parser.add_argument(
        "--sleep",
        nargs="+",
        choices=("on", "off"),
        default=["on"],
        help="SimConfig.sleep_at_rest: resting strands skip the solve (both: compare in one run)",
    )
    parser.add_argument(
        "--contact-cells",
        type=int,
        nargs="+",
        default=[None],
        help="contact grid cells per contact distance to compare "
        "(SolverOptions.contact_cells_per_reach; default: the solver's choice)",
    )
    parser.add_argument(
        "--contact-threads",
        type=int,
        nargs="+",
        default=[None],
        help="threads per particle in the contact pass to compare (SolverOptions.contact_threads)",
    )
    parser.add_argument(
        "--split-sweep",
        nargs="+",
        choices=("on", "off"),
        default=["off"],
        help="SolverOptions.split_sweep: the follow-the-leader sweep in its own kernel (both: compare)",
    )
    parser.add_argument(
        "--contact-spacing",
        type=float,
        nargs="+",
        default=[None],
        help="SimConfig.contact_spacing values to compare (0: every particle in contact; default: the preset's)",
    )
    parser.add_argument(
        "--graph",
        choices=["on", "off"],
        nargs="+",
        default=["on", "off"],
        help="CUDA graph capture of the step (both: compare in one run; per-kernel times come from the 'off' rows)",
    )
    parser.add_argument(
        "--sim", type=sim_overrides, default={}, help="SimConfig overrides (a JSON object), e.g. '{\"max_speed\": 0}'"
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device)
    rows = []
    configs = [
        (w, g, lanes, sleep == "on", cells, threads, spacing, regs or None, split == "on")
        for w in args.worlds
        for split in args.split_sweep
        for lanes in (args.lanes if device.is_cuda else [None])
        for regs in (args.solve_registers if device.is_cuda else [0])
        for sleep in args.sleep
        for cells in args.contact_cells
        for threads in args.contact_threads
        for spacing in args.contact_spacing
        for g in ([mode == "on" for mode in args.graph] if device.is_cuda else [False])
    ]
    for worlds, use_graph, lanes, sleep, cells, threads, spacing, registers, split in configs:
        solver = make_solver(args, worlds, use_graph, lanes, sleep, cells, threads, spacing, registers, split)
        sec, contact_step, first_timed = timed_steps(solver, args.steps, args.from_step)
        cfg = solver.config
        particles = worlds * solver.num_strands * solver.num_vertices
        row = {
            "worlds": worlds,
            "graph": use_graph,
            "lanes_per_strand": solver.lanes_per_strand,
            "solve_registers": solver.solve_registers,
            "split_sweep": solver.split_sweep,
            "sleep_at_rest": sleep,
            "contact_cells_per_reach": solver.contact_grid.sorted.cells_per_reach if solver.contact_grid else None,
            "contact_threads": solver.contact_threads,
            "contact_spacing": cfg.contact_spacing,
            "max_speed": cfg.max_speed,
            "contact_particles": solver.contact_grid.count if solver.contact_grid else 0,
            "strands": solver.num_strands,
            "vertices": solver.num_vertices,
            "comb_in_hair_from_step": contact_step,
            "timed_from_step": first_timed,
            "moving_fraction": moving_fraction(solver),
            "query_fraction": query_fraction(solver),
            "gravity_fraction": float(solver.gravity_flags()[~solver.paused_worlds()].mean()),
            "ms_per_step": sec * 1e3,
            "steps_per_s": 1.0 / sec,
            "world_steps_per_s": worlds / sec,
            "particle_substep_iterations_per_s": particles * cfg.substeps * cfg.max_iterations / sec,
            "min_dram_GB_per_s": particles * cfg.substeps * BYTES_PER_PARTICLE_SUBSTEP / sec / 1e9,
        }
        if not use_graph:
            row["kernel_ms_per_step"] = kernel_times(solver)
        rows.append(row)
        print(
            f"B={worlds:3d} graph={str(use_graph):5s} lanes={solver.lanes_per_strand:3d} "
            f"regs={solver.solve_registers or 'auto'} split={'on ' if solver.split_sweep else 'off'} "
            f"sleep={'on ' if sleep else 'off'} cells={row['contact_cells_per_reach']} "
            f"contact threads={solver.contact_threads} spacing={cfg.contact_spacing:g} max speed={cfg.max_speed:g} "
            f"({row['contact_particles']} in contact) "
            f"{solver.num_strands}x{solver.num_vertices}, steps {first_timed}-{first_timed + args.steps - 1} "
            f"({100 * row['moving_fraction']:.0f} % moving, {100 * row['query_fraction']:.0f} % of the contact "
            f"particles querying, {100 * row['gravity_fraction']:.0f} % of the strands with gravity): "
            f"{row['ms_per_step']:8.2f} ms/step  {row['steps_per_s']:8.1f} steps/s  "
            f"{row['world_steps_per_s']:9.1f} world-steps/s  "
            f"{row['particle_substep_iterations_per_s']:.3g} particle-substep-iter/s  "
            f"min DRAM {row['min_dram_GB_per_s']:.1f} GB/s"
        )
        for name, ms in row.get("kernel_ms_per_step", {}).items():
            print(f"      {name:40s} {ms:8.3f} ms/step")
        write_result(args, device, rows)  # after every row: a run cut short keeps what it measured


def write_result(args: argparse.Namespace, device, rows: list[dict]) -> None:
    if not args.json:
        return
    result = {
        "device": device.name if device.is_cuda else platform.processor() or platform.machine(),
        "warp": wp.__version__,
        "preset": args.preset,
        "style": args.style,
        "inter_strand_contacts": not args.no_contacts,
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
