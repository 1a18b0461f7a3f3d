"""How far the comb's push spreads through the hair along the demo stroke: the strands it moved, and how many
of those lie far from the comb's path (what the dataset's `nonlocal_change` filter counts as a cascade).

    python tools/contact_spread.py --preset cpu-small --steps 120 --every 20
    python tools/contact_spread.py --preset paper --steps 70 --sim '{"gravity_mode": "off"}' --json out/spread.json
    python tools/contact_spread.py --preset paper --strands 300 --steps 150 --sim '{"max_speed": 0}'

Every `--every` steps it prints: strands moved farther than `--moved-m` from rest; of them, those whose every
rest vertex lies farther than `--far-m` from the comb's centre line so far (the stroke from its start to this
step); strands with a rest vertex within 1 cm of that path; particles whose last substep moved them; strands
with gravity on; strands asleep; the fastest particle and the largest displacement from rest. `--sim`
overrides SimConfig fields (a JSON object), to compare contact and gravity settings on the same stroke
(docs/perf-history.md, "What spreads the comb's push").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hairbot.commands.args import add_demo_hair_arguments, sim_overrides
from hairbot.data.store import write_json
from hairbot.demos.sim_stroke import demo_hair, demo_stroke
from hairbot.errors import ConfigError
from hairbot.sim import HairSolver, SimConfig, checks, contacts
from hairbot.sim.rollout import tool_pose_at
from hairbot.state.motion import distance_to_tool_poses
from hairbot.stroke import Stroke

NEAR_M = 0.01
"""A strand is near the comb's path when a rest vertex lies within this of it, m."""


def spread(
    solver: HairSolver, stroke: Stroke, steps: int, every: int, moved_m: float = 0.002, far_m: float = 0.05
) -> list[dict]:
    """Run the first world along `stroke` for `steps` steps; a row of counts every `every` steps."""
    dt = solver.config.dt
    rest = solver.rest_positions()[0]  # [S, N, 3], head frame
    points = rest.reshape(-1, 3)
    tip, axis, _ = tool_pose_at(stroke, 0.0)
    solver.set_tool(tip, axis, teleport=True)
    tips, axes = [tip], [axis]
    rows = []
    for k in range(1, steps + 1):
        tip, axis, active = tool_pose_at(stroke, k * dt)
        solver.set_tool(tip, axis, active=active)
        solver.step()
        if active:  # after the stroke the comb is parked far away: not part of its path
            tips.append(tip)
            axes.append(axis)
        if k % every:
            continue
        to_path = distance_to_tool_poses(points, np.array(tips), np.array(axes), solver.config.tool_length)
        to_path = to_path.reshape(rest.shape[:2]).min(axis=1)  # [S]: the strand's nearest rest vertex
        displacement = checks.strand_displacement(solver.positions()[0], rest)
        moved = displacement > moved_m
        x, x_start = solver.x.numpy(), solver.x_start.numpy()
        state = solver.get_state()
        rows.append(
            {
                "step": k,
                "moved": int(moved.sum()),
                "moved_far": int((moved & (to_path > far_m)).sum()),
                "near": int((to_path < NEAR_M).sum()),
                "moving_particles": int((np.linalg.norm(x - x_start, axis=1) > contacts.MOVING_M).sum()),
                "gravity_strands": int(state.gravity_on[0].sum()),
                "resting_strands": int(state.resting[0].sum()),
                "fastest_m_s": float(np.linalg.norm(state.velocities[0], axis=-1).max()),
                "largest_displacement_m": float(displacement.max()),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_demo_hair_arguments(parser)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--moved-m", type=float, default=0.002, help="a strand moved when a vertex moved this far")
    parser.add_argument("--far-m", type=float, default=0.05, help="far: every vertex this far from the path")
    parser.add_argument(
        "--sim", type=sim_overrides, default={}, help="SimConfig overrides, e.g. '{\"hair_friction\": 0}'"
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.steps < 1 or args.every < 1:
        parser.error("--steps and --every must be >= 1")
    try:
        cfg = SimConfig.preset(args.preset).replace(**args.sim)
    except (TypeError, ConfigError) as exc:
        parser.error(f"--sim: {exc}")
    hair = demo_hair(args.preset, args.style, args.strands, args.vertices)
    solver = HairSolver(hair.positions, cfg, twist_gap=hair.twist_gap, device=args.device)
    strands = solver.num_strands
    rows = spread(solver, demo_stroke(solver.head), args.steps, args.every, args.moved_m, args.far_m)
    for r in rows:
        print(
            f"step {r['step']:4d}: {r['moved']:5d} of {strands} strands moved > {args.moved_m * 1e3:g} mm, "
            f"{r['moved_far']:5d} of them > {args.far_m * 1e2:g} cm from the comb's path; {r['near']:5d} "
            f"strands within {NEAR_M * 1e2:g} cm of it; {r['moving_particles']} particles moving, "
            f"{r['gravity_strands']} strands with gravity, {r['resting_strands']} asleep; fastest particle "
            f"{r['fastest_m_s']:.2f} m/s, largest displacement {r['largest_displacement_m'] * 1e3:.0f} mm",
            flush=True,
        )
    if args.json:
        write_json(
            args.json,
            {
                "preset": args.preset,
                "style": args.style,
                "device": args.device,
                "sim": args.sim,
                "strands": strands,
                "rows": rows,
            },
        )


if __name__ == "__main__":
    main()
