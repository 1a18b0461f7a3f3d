"""Speed of the learned dynamics models: one-step predictions per second (`LearnedDynamics.predict`, motion map
included) and training steps per second of both phases, per model preset, batch and device.

    python tools/bench_dynamics.py --presets cpu-small --batch 4 --json out/bench_dynamics.json        # CPU
    python tools/bench_dynamics.py --presets paper --batch 48 96 --device cuda --json out/b.json     # GPU

The models are untrained (their speed does not depend on the weights); states are random occupancy with unit
orientations on each preset's grid, motions random key poses through the grid's middle.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch


def random_states(grid, batch: int, seed: int = 0):
    from hairbot.state import HairState, canonical_sign

    rng = np.random.default_rng(seed)
    occupancy = rng.random((batch, *grid.shape)) < 0.05
    orientation = rng.normal(size=(*occupancy.shape, 3)).astype(np.float32)
    orientation /= np.linalg.norm(orientation, axis=-1, keepdims=True)
    orientation = np.where(occupancy[..., None], canonical_sign(orientation), 0.0).astype(np.float32)
    return HairState(occupancy=occupancy, orientation=orientation, grid=grid)


def random_motions(grid, batch: int, poses: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    middle = np.asarray(grid.origin_m) + 0.5 * np.asarray(grid.shape) * grid.voxel_m
    tips = middle + rng.normal(scale=0.03, size=(batch, poses, 3))
    axes = np.tile([0.0, 0.0, 1.0], (batch, poses, 1)) + rng.normal(scale=0.1, size=(batch, poses, 3))
    return tips.astype(np.float32), axes.astype(np.float32)


def timed(fn, warmup: int, repeats: int, device: torch.device) -> float:
    """Median seconds of fn() over `repeats` runs after `warmup` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def bench_preset(preset: str, batch: int, device: torch.device, warmup: int, repeats: int) -> dict:
    from hairbot.dynamics import LearnedDynamics
    from hairbot.state.motion import motion_map_from_poses

    model = LearnedDynamics.from_config(preset, max_batch=batch)
    model.model.to(device)
    grid, motion = model.grid, model.motion
    states = random_states(grid, batch)
    tips, axes = random_motions(grid, batch, motion.num_poses)
    predict_s = timed(lambda: model.predict(states, (tips, axes)), warmup, repeats, device)
    row = {
        "preset": preset,
        "batch": batch,
        "device": str(device),
        "parameters": sum(p.numel() for p in model.model.parameters()),
        "predict_s": predict_s,
        "predictions_per_s": batch / predict_s,
    }
    # A phase-2 training step: the motion path learns, the autoencoder and its codebooks stay frozen.
    editor = model.model.train()
    torch_states = states.to_torch(device)
    motion_map = motion_map_from_poses(
        torch.as_tensor(tips, device=device), torch.as_tensor(axes, device=device), grid, motion
    )
    optimiser = torch.optim.AdamW([p for p in editor.parameters() if p.requires_grad], lr=1e-4)

    def dynamics_step():
        optimiser.zero_grad(set_to_none=True)
        _, losses = editor(torch_states, motion_map, torch_states)
        losses["total"].backward()
        optimiser.step()

    row["dynamics_train_step_s"] = timed(dynamics_step, warmup, repeats, device)
    row["dynamics_train_samples_per_s"] = batch / row["dynamics_train_step_s"]
    if device.type == "cuda":
        row["peak_memory_gib"] = torch.cuda.max_memory_allocated(device) / 2**30
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--presets", nargs="+", default=["cpu-small"], help="model presets (tiny, cpu-small, paper)")
    parser.add_argument("--batch", type=int, nargs="+", default=[4], help="motions per prediction batch")
    parser.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = parser.parse_args()
    device = torch.device(args.device)
    rows = []
    for preset in args.presets:
        for batch in args.batch:
            row = bench_preset(preset, batch, device, args.warmup, args.repeats)
            rows.append(row)
            print(
                f"{preset:10s} batch {batch:3d} on {device}: {row['predictions_per_s']:8.2f} predictions/s, "
                f"dynamics training {row['dynamics_train_samples_per_s']:7.2f} samples/s",
                file=sys.stderr,
            )
    report = {"torch": torch.__version__, "threads": torch.get_num_threads(), "rows": rows}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
