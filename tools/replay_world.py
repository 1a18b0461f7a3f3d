"""Replay one world of a dataset unit on its own and print what its recorded states were checked for: the
largest segment stretch and head penetration of each, and the comb's load along the way. For a filtered sample
("why was it removed?") or a device comparison: the unit's strokes and plan come from the dataset's manifest,
exactly as `hairbot data generate` made them.

    python tools/replay_world.py DATASET --unit long_straight_middle-0000 --world 21
    python tools/replay_world.py DATASET --unit pixie-0001 --world 3 --device cuda:0 --save-at 240 --out x.npz

On the CPU a world simulated alone follows the batched run bit for bit, so the printed checks equal the
shard's `states/stretch` and `states/penetration_m` (tested); a CUDA run differs by round-off.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import warp as wp

from hairbot.data.generate import GenerateConfig, sample_unit, work_units
from hairbot.data.simulate import settled_hair
from hairbot.data.store import read_manifest
from hairbot.errors import SimulationDiverged
from hairbot.head import default_head
from hairbot.sim import HairSolver, checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--unit", required=True, help="unit name, e.g. long_straight_middle-0000")
    parser.add_argument("--world", type=int, required=True)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--every", type=int, default=20, help="also report every this many steps (0: only states)")
    parser.add_argument("--save-at", type=int, default=None, help="save the positions (head frame) at this step")
    parser.add_argument("--out", type=Path, default=None, help="the .npz for --save-at")
    parser.add_argument("--json", type=Path, default=None, help="write the recorded states' checks here")
    args = parser.parse_args()
    if (args.save_at is None) != (args.out is None):
        parser.error("--save-at and --out go together")

    config = GenerateConfig.from_dict(read_manifest(args.dataset)["config"])
    units = {u.name: u for u in work_units(config)}
    if args.unit not in units:
        parser.error(f"--unit: {args.unit!r} is not a unit of {args.dataset}; its units: {', '.join(units)}")
    hair, strokes, plan = sample_unit(config, units[args.unit])
    w = args.world
    if not 0 <= w < plan.worlds:
        parser.error(f"--world: expected 0..{plan.worlds - 1}, received {w}")
    recorded = {int(plan.state_step[r]): r for r in range(plan.num_states) if plan.state_world[r] == w}
    last = int(plan.world_steps[w])

    wp.init()
    rest = hair.positions.astype(np.float32)
    head = default_head()
    pinned = config.sim.pinned_vertices
    solver = HairSolver(rest[None], config.sim, twist_gap=hair.twist_gap, device=args.device)
    settled = settled_hair(config, hair.style, args.device)  # gravity "always": the units start settled
    if settled is not None:
        solver.set_state(settled.state_for(1))
    solver.set_tool(plan.tool_tip[w : w + 1, 0], plan.tool_axis[w : w + 1, 0], active=False, teleport=True)
    print(
        f"{args.unit} world {w} on {args.device}: {last} steps, states {sorted(recorded.values())} at steps "
        f"{sorted(recorded)}"
    )
    states = []
    for step in range(1, max(last, args.save_at or 0) + 1):
        solver.set_tool(
            plan.tool_tip[w : w + 1, step], plan.tool_axis[w : w + 1, step], active=plan.tool_active[w : w + 1, step]
        )
        try:
            solver.step()
        except SimulationDiverged as exc:
            print(f"step {step}: diverged ({exc})")
            break
        force = float(np.linalg.norm(solver.tool_force()[0]))
        if step in recorded or step == args.save_at or (args.every and step % args.every == 0):
            x = solver.positions("head")[0]
            stretch, depth = checks.max_stretch(x, rest), checks.head_penetration(head, x, pinned)
            state = recorded.get(step)
            print(
                f"step {step:5d} {'state ' + str(state) if state is not None else '':>10s}: stretch "
                f"{100 * stretch:6.2f} %  head penetration {1000 * depth:5.2f} mm  comb load {force:6.2f} N"
            )
            if state is not None:
                states.append(
                    {"state": state, "step": step, "stretch": stretch, "penetration_m": depth, "force_n": force}
                )
            if step == args.save_at:
                np.savez(
                    args.out,
                    positions=x,
                    rest=rest,
                    step=step,
                    tool_tip=plan.tool_tip[w, step],
                    tool_axis=plan.tool_axis[w, step],
                )
                print(f"saved {args.out}")
    if args.json is not None:
        args.json.write_text(
            json.dumps({"unit": args.unit, "world": w, "device": args.device, "states": states}, indent=1)
        )


if __name__ == "__main__":
    main()
