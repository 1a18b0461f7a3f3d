"""Benchmark the coupled scene (arm + hair): steps/s of one world on the CPU (MuJoCo + Warp hair) and of B
worlds batched (MuJoCo Warp + batched hair) on any Warp device.

    python tools/bench_scene.py --device cpu --worlds 1
    python tools/bench_scene.py --device cuda:0 --worlds 1 8 32 --json out/bench_scene.json

Each world's arm follows the same planned scalp stroke through the hair. IK + timing + safety per stroke:
tools/bench_ik.py.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import warp as wp

from hairbot.hair.styles import make_hairstyle
from hairbot.robot import plan_stroke
from hairbot.scene import HairScene
from hairbot.scene.batched import BatchedHairScene
from hairbot.sim.config import PRESET_SIZES
from hairbot.stroke import Track, scalp_stroke


def targets(plan, t: float) -> np.ndarray:
    """The plan's joint targets at time t, s (its last sample after it ends)."""
    return Track(plan.t, plan.q).at(t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--preset", default="cpu-small", choices=sorted(PRESET_SIZES))
    p.add_argument("--style", default="short_crop")
    p.add_argument("--worlds", type=int, nargs="+", default=[1])
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    from hairbot.sim.config import SimConfig

    strands, vertices = PRESET_SIZES[a.preset]
    hair = make_hairstyle(a.style, num_strands=strands, num_vertices=vertices)
    cfg = SimConfig.preset(a.preset)
    rows = []
    device = wp.get_device(a.device)
    for worlds in a.worlds:
        if worlds == 1 and device.is_cpu:
            scene = HairScene(hair, cfg, device=a.device)
            step = scene.step
            head = scene.solver.head
            q0 = scene.arm_qpos
            kind = "HairScene (MuJoCo C + Warp hair)"
        else:
            batched = BatchedHairScene(hair, worlds, cfg, device=a.device)
            step = lambda target, b=batched, n=worlds: b.step(np.repeat(target[None], n, axis=0))  # noqa: E731
            head = batched.solver.head
            q0 = batched.arm_qpos()[0]
            kind = "BatchedHairScene (MuJoCo Warp + batched Warp hair)"
        plan = plan_stroke(scalp_stroke(head, [0.55, 0.35, 1.0], [0.55, -0.35, 1.0], poses=5), q0)
        dt = 0.002
        for k in range(3):  # warm-up: compile, capture
            step(targets(plan, (k + 1) * dt))
        wp.synchronize_device(device)
        start = time.perf_counter()
        for k in range(a.steps):
            step(targets(plan, (k + 4) * dt))
        wp.synchronize_device(device)
        sec = (time.perf_counter() - start) / a.steps
        row = {
            "worlds": worlds,
            "kind": kind,
            "ms_per_step": sec * 1e3,
            "steps_per_s": 1 / sec,
            "world_steps_per_s": worlds / sec,
            "strands": strands,
            "vertices": vertices,
        }
        rows.append(row)
        print(
            f"{kind}: B={worlds:3d} {strands}x{vertices}: {row['ms_per_step']:.2f} ms/step, "
            f"{row['world_steps_per_s']:.1f} world-steps/s (2 ms MuJoCo steps, 1 hair substep each)"
        )
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"device": a.device, "preset": a.preset, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
