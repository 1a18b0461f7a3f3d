"""Where a dataset unit's simulation time goes: ms per step over the unit's rollout, with the worlds still
running and the share of moving particles, and the per-kernel time at chosen steps.

    python tools/profile_rollout.py --device cuda:0 --preset paper --worlds 32 --at 100 300 500
    python tools/profile_rollout.py --device cuda:0 --preset paper --worlds 32 --kinematic-only --at 100 200
    python tools/profile_rollout.py --device cpu --preset cpu-small --worlds 2 --at 50 --every 10   # smoke run

It samples the unit `hairbot data generate` would (first unit of the style, one stroke per world), steps it
exactly as the generator does (finished worlds paused), and synchronizes after every step to time it; at
each `--at` step it also times the kernels over two extra steps (comb held), then rewinds the solver to the
step, so the rollout goes on unchanged. `bench_sim` times the demo stroke; this is what the dataset pays.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import warp as wp

from hairbot.commands.args import sim_overrides
from hairbot.data import preset_config, work_units
from hairbot.data.generate import sample_unit, step_unit, unit_solver
from hairbot.errors import ConfigError
from hairbot.hair.styles import TRAIN_STYLES
from hairbot.sim.profile import kernel_times, moving_fraction


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="cpu | cuda:0")
    parser.add_argument("--preset", default="cpu-small", help="cpu-small | paper")
    parser.add_argument("--style", default=TRAIN_STYLES[0])
    parser.add_argument("--worlds", type=int, default=None, help="worlds of the unit (default: the preset's)")
    parser.add_argument("--strands", type=int, default=None)
    parser.add_argument("--vertices", type=int, default=None)
    parser.add_argument("--kinematic-only", action="store_true", help="drive the hair with the sampled strokes")
    parser.add_argument("--sim", type=sim_overrides, default=None, help="SimConfig overrides (a JSON object)")
    parser.add_argument("--at", type=int, nargs="*", default=[], help="steps at which to time the kernels")
    parser.add_argument("--every", type=int, default=25, help="steps per row of the timeline")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.every < 1:
        parser.error("--every must be >= 1")
    wp.config.log_level = wp.LOG_WARNING

    overrides = {
        "strokes_per_world": 1,
        **{
            k: v
            for k, v in (("worlds", args.worlds), ("strands", args.strands), ("vertices", args.vertices))
            if v is not None
        },
    }
    if args.kinematic_only:
        overrides["tool_path"] = "stroke"
    if args.sim is not None:
        overrides["sim"] = args.sim
    try:
        probe = preset_config(args.preset, styles=(args.style,), motions=1, seed=args.seed, **overrides)
        config = preset_config(
            args.preset, styles=(args.style,), motions=probe.motions_per_unit, seed=args.seed, **overrides
        )
    except ConfigError as exc:
        parser.error(str(exc))
    hair, _, plan = sample_unit(config, work_units(config)[0])
    outside = [k for k in args.at if not 2 <= k <= plan.steps]
    if outside:
        parser.error(f"--at {outside}: the unit runs steps 1-{plan.steps}, and step 1 (compiling) is not timed")
    solver = unit_solver(config, plan, hair, args.device)
    last_step = plan.world_steps
    print(
        f"{args.preset} on {args.device}: {config.strands} x {config.vertices} strands of {args.style}, "
        f"{plan.worlds} worlds, {plan.steps} steps ({config.tool_path} tool path); "
        f"{int(last_step.sum())} world-steps simulated"
    )

    timeline, kernels = [], {}
    window, window_start = 0.0, 2
    for step, _ in step_unit(solver, plan):
        if step == 1:  # compiling and the graph capture are not the rollout's
            wp.synchronize_device(solver.device)
            clock = time.perf_counter()
            continue
        wp.synchronize_device(solver.device)
        now = time.perf_counter()
        window += now - clock
        if step in args.at:
            state = solver.get_state()
            kernels[step] = kernel_times(solver)
            solver.set_state(state)
            print(
                f"  kernels at step {step}: "
                + ", ".join(f"{k} {v:.2f} ms" for k, v in kernels[step].items() if v >= 0.01)
            )
        if step % args.every == 0 or step == plan.steps:
            running = int((last_step >= step).sum())
            row = {
                "steps": [window_start, step],
                "ms_per_step": 1e3 * window / (step - window_start + 1),
                "worlds_running": running,
                "moving_fraction": moving_fraction(solver),
            }
            timeline.append(row)
            print(
                f"  steps {window_start:4d}-{step:4d}: {row['ms_per_step']:8.2f} ms/step, {running:3d} worlds "
                f"running, {100 * row['moving_fraction']:3.0f} % of the particles moving"
            )
            window, window_start = 0.0, step + 1
        clock = time.perf_counter()

    total_ms = sum(r["ms_per_step"] * (r["steps"][1] - r["steps"][0] + 1) for r in timeline)
    world_steps = int(last_step.sum()) - plan.worlds  # step 1 untimed
    print(f"  {total_ms / 1e3:.1f} s for steps 2-{plan.steps}: {1e3 * world_steps / total_ms:.1f} world-steps/s")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "machine": platform.processor() or platform.machine(),
                    "device": args.device,
                    "preset": args.preset,
                    "style": args.style,
                    "worlds": plan.worlds,
                    "steps": plan.steps,
                    "tool_path": config.tool_path,
                    "sim": config.to_dict()["sim"],
                    "world_steps_per_s": 1e3 * world_steps / total_ms,
                    "timeline": timeline,
                    "kernel_ms_per_step": {str(k): v for k, v in kernels.items()},
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
