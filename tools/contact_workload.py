"""The inter-strand contacts' workload along the demo stroke: how many particles query the contact grid, and
how many candidates, partners within 2 r and contacts each finds.

    python tools/contact_workload.py --preset cpu-small --at 40 60
    python tools/contact_workload.py --preset paper --at 38 45 60 --json out/contact_workload.json

At each step in `--at` it replays the next substep's prediction (x_start = x, x += v h, as `integrate` does)
and walks the same (2 n + 1)^3 cells of the same grid as `hairbot.sim.contacts.inter_strand_contacts`,
counting instead of correcting (it leaves out the pass's pruning of cells beyond 2 r). The counts say what the pass's
time is made of: moving particles x candidates.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import warp as wp

from hairbot.commands.args import add_demo_hair_arguments
from hairbot.demos.sim_stroke import demo_hair, demo_stroke
from hairbot.sim import HairSolver, SimConfig, contacts
from hairbot.sim.rollout import tool_pose_at


@wp.kernel
def count_contacts(s: contacts.SortedParticles, radius: float, out: wp.array(dtype=wp.vec3)):
    """Per moving particle: (candidates its cells hold, other-strand partners within 2 r, contacts)."""
    i = wp.tid()
    if not contacts.queries(s.x[i]):
        return
    p = s.order[i]
    code = wp.abs(s.x[i][3])
    xi = contacts.position(s.x[i])
    reach = 2.0 * radius
    own = contacts.cell_of(xi, s.cell_width)
    found = wp.vec3(0.0, 0.0, 0.0)
    n = s.cells_per_reach
    side = 2 * n + 1
    for c in range(side * side * side):
        cell = own + wp.vec3i(c % side - n, (c // side) % side - n, c // (side * side) - n)
        slot = contacts.cell_slot(cell, p // s.particles_per_world, s.dim)
        for k in range(s.start[slot], s.end[slot]):
            found[0] += 1.0
            if contacts.on_strand(s.x[k], code):
                continue
            dist = wp.length(xi - contacts.position(s.x[k]))
            if dist < reach:
                found[1] += 1.0
                if dist < wp.min(reach, wp.length(s.x_start[i] - s.x_start[k])):
                    found[2] += 1.0
    out[p] = found


def workload(solver: HairSolver, cells_per_reach: int = 1) -> dict:
    """Counts for the substep that would follow the solver's current state."""
    cfg = solver.config
    h = cfg.substep_dt
    dev = solver.device
    x = solver.x.numpy()
    per_particle = solver.num_strands * solver.num_vertices
    gravity = np.repeat(solver.gravity.numpy(), per_particle, axis=0)
    gravity_on = np.repeat(solver.gravity_on.numpy(), solver.num_vertices)[:, None]
    free = (solver.inv_mass.numpy() > 0.0)[:, None]  # pinned particles follow the (here resting) head
    predicted = x + free * (solver.v.numpy() * cfg.damping + gravity * (h * gravity_on)) * h  # as integrate()
    xs = wp.array(x, dtype=wp.vec3, device=dev)
    xp = wp.array(predicted, dtype=wp.vec3, device=dev)
    strides = solver.contact_grid.strides.numpy() if solver.contact_grid is not None else None
    grid = contacts.ContactGrid(
        solver.num_worlds, solver.num_strands, solver.num_vertices, cfg.particle_radius, dev, cells_per_reach, strides
    )
    grid.build(xp, xs, solver.inv_mass)
    out = wp.zeros(len(x), dtype=wp.vec3, device=dev)
    wp.launch(count_contacts, grid.count, inputs=[grid.sorted, cfg.particle_radius, out], device=dev)
    counts = out.numpy()
    moving = counts[:, 0] > 0
    stats = {
        "particles": len(x),
        "in_contact": grid.count,
        "moving": int(moving.sum()),
        "gravity_strands": int(solver.gravity_on.numpy().sum()),
        "resting_strands": int(solver.resting.numpy().sum()),
    }
    for k, name in enumerate(("candidates", "within_2r", "contacts")):
        c = counts[moving, k] if moving.any() else np.zeros(1)
        stats[name] = {"mean": float(c.mean()), "p95": float(np.percentile(c, 95)), "max": float(c.max())}
    stats["candidate_checks"] = float(counts[:, 0].sum())
    return stats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_demo_hair_arguments(parser)
    parser.add_argument("--at", type=int, nargs="+", default=[40, 60], help="steps of the stroke to count at")
    parser.add_argument("--contact-cells", type=int, default=1, help="contact grid cells per contact distance")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    hair = demo_hair(args.preset, args.style, args.strands, args.vertices)
    strands, vertices = hair.positions.shape[:2]
    solver = HairSolver(hair.positions, SimConfig.preset(args.preset), twist_gap=hair.twist_gap, device=args.device)
    stroke = demo_stroke(solver.head)
    tip, axis, _ = tool_pose_at(stroke, 0.0)
    solver.set_tool(tip, axis, teleport=True)
    rows = []
    for k in range(1, max(args.at) + 1):
        tip, axis, _ = tool_pose_at(stroke, k * solver.config.dt)
        solver.set_tool(tip, axis)
        solver.step()
        if k in args.at:
            row = {"step": k, **workload(solver, args.contact_cells)}
            rows.append(row)
            c = row["candidates"]
            print(
                f"step {k:4d}: {row['moving']:7d} of {row['particles']} particles query the grid "
                f"({row['gravity_strands']} strands with gravity, {row['resting_strands']} asleep); per query "
                f"{c['mean']:.0f} candidates (p95 {c['p95']:.0f}, max {c['max']:.0f}), "
                f"{row['within_2r']['mean']:.0f} within 2 r, {row['contacts']['mean']:.1f} contacts; "
                f"{row['candidate_checks']:.3g} candidate checks",
                flush=True,
            )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "preset": args.preset,
                    "style": args.style,
                    "device": args.device,
                    "strands": strands,
                    "vertices": vertices,
                    "rows": rows,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
