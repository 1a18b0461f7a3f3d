"""Speed of one MPPI planning step (`Planner.plan`): K samples x H predictions + the strand-level cost, and where
the time goes (prediction, cost, sampling, robot feasibility), per dynamics model and device.

    python tools/bench_planning.py --dynamics learned --model cpu-small --json out/bench_planning.json   # CPU
    python tools/bench_planning.py --dynamics identity --json out/bench_planning_identity.json
    python tools/bench_planning.py --dynamics learned --model RUN_FOLDER --device cuda   # GPU, a paper-size model
    python tools/bench_planning.py --strands 30 --vertices 8 --samples 4 --repeats 1 --warmup 0   # a smoke run

One MPPI step, as issue 25 times it (target: <= 10 s on 2 CPU cores at cpu-small, <= 1 s on an H100/H200 at
paper size): one `plan()` of `--iterations` MPPI iterations (default 1) of `--samples` samples (48) over a
`--horizon` (2) stroke horizon; the planner's default runs 3 iterations (`--iterations 3`). Every repeat builds
a fresh `Planner` (empty robot-check cache) with the same seed, so every repeat does the same work; the first
`--warmup` repeats are not counted (they load the IK problem and the allocator). Reported: median and min of
the plan's wall time, and per stage the median exclusive time (a stage nested in another counts for the outer):

    predict       `DynamicsModel.predict` (K accepted samples x H steps, batched per step)
    cost          `StrandCost` (segment tracing of the predicted states + CD_strand to the goal)
    sampling      the noise draws' prefilter (every stroke path over the scalp) and the redraws
    decode        parameters -> `Stroke`s for the predictions
    robot_checks  `ActionSpace.check` (IK, Ruckig timing, every safety rule; the samples that carry the
                  MPPI weight, lazily), decode of the checked stroke included
    other         the rest (MPPI weights and update, bookkeeping)

States: the goal is `--style`'s procedural strands (cpu-small size by default) voxelized on the grid; the current
state is the same strands bent by a smooth random displacement field (`hairbot.data.pretraining.deform_strands`,
`--seed`), so the samples' costs differ. The grid is the learned model's (`--grid model`, the default) or the
cpu-small / paper grid for the identity model. The table goes to stderr, --json writes every repeat, the
summary and the machine (with the load average: on a shared machine other jobs slow it down).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

STAGES = ("predict", "cost", "sampling", "decode", "robot_checks", "other")


class StageTimer:
    """Exclusive wall time per stage: a stage entered while another is running counts for the outer one."""

    def __init__(self, device: torch.device):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._active: str | None = None
        self._sync = device.type == "cuda"

    @contextmanager
    def stage(self, name: str):
        if self._active is not None:
            yield
            return
        self._active = name
        if self._sync:
            torch.cuda.synchronize()
        start = time.perf_counter()
        try:
            yield
        finally:
            if self._sync:
                torch.cuda.synchronize()
            self.seconds[name] += time.perf_counter() - start
            self.calls[name] += 1
            self._active = None

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            with self.stage(name):
                return fn(*args, **kwargs)

        return timed


class _TimedCost:
    """The planner's `StrandCost` with its calls timed (attributes forwarded)."""

    def __init__(self, cost, timer: StageTimer):
        self._cost, self._timer = cost, timer

    def __call__(self, states):
        with self._timer.stage("cost"):
            return self._cost(states)

    def __getattr__(self, name):
        return getattr(self._cost, name)


def instrument(planner, timer: StageTimer) -> None:
    """Route the planner's predictions, cost, prefilter, decode and robot checks through `timer`."""
    space = planner.space
    space.check = timer.wrap("robot_checks", space.check)
    space.prefilter = timer.wrap("sampling", space.prefilter)
    space.decode = timer.wrap("decode", space.decode)
    planner.dynamics.predict = timer.wrap("predict", planner.dynamics.predict)
    planner.cost = _TimedCost(planner.cost, timer)


def machine_info(device: torch.device) -> dict:
    """The keys of tools/bench_perception.py's "machine", plus the load, the thread settings and the commit."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
        ).stdout.strip()
    except OSError:
        commit = ""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "cuda": torch.cuda.get_device_name(device) if device.type == "cuda" else None,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "commit": commit,
        "torch": torch.__version__,
    }


def _cpu_model() -> str | None:
    """The CPU's model name from /proc/cpuinfo (Linux), else None."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def make_states(style: str, strands: int, vertices: int, grid, seed: int):
    """(current, goal): the style's strands bent by a smooth random field, and the neat strands, voxelized."""
    from hairbot.data.pretraining import deform_strands
    from hairbot.hair.styles import make_hairstyle
    from hairbot.state.voxelize import voxelize_strands

    neat = np.asarray(make_hairstyle(style, num_strands=strands, num_vertices=vertices, seed=0).positions)
    bent = deform_strands(neat, np.random.default_rng(seed), amplitude_m=0.02, bumps=4)
    return voxelize_strands(bent, grid, seed=0), voxelize_strands(neat, grid, seed=0)


def make_dynamics(args, device: torch.device):
    from hairbot.dynamics import IdentityDynamics
    from hairbot.dynamics.config import DynamicsModelConfig
    from hairbot.state import GridConfig

    if args.dynamics == "learned":
        from hairbot.dynamics.learned import LearnedDynamics

        batch = {} if args.max_batch is None else {"max_batch": args.max_batch}
        model = LearnedDynamics.load(args.model, device=device, **batch)
        if args.grid not in ("model", None):
            print(f"--grid {args.grid} ignored: the learned model's grid is its own", file=sys.stderr)
        return model
    grids = {"model": DynamicsModelConfig.preset("cpu-small").grid, "cpu-small": None, "paper": GridConfig()}
    grids["cpu-small"] = grids["model"]
    return IdentityDynamics(grid=grids[args.grid])


def bench(args) -> dict:
    from hairbot import Planner, PlannerConfig
    from hairbot.planning import MPPIConfig
    from hairbot.sim.config import PRESET_SIZES

    device = torch.device(args.device)
    dynamics = make_dynamics(args, device)
    default_s, default_n = PRESET_SIZES["cpu-small"]
    strands, vertices = args.strands or default_s, args.vertices or default_n
    current, goal = make_states(args.style, strands, vertices, dynamics.grid, args.seed)
    config = PlannerConfig(
        mppi=MPPIConfig(num_samples=args.samples, horizon=args.horizon, iterations=args.iterations, seed=args.seed)
    )
    runs = []
    for r in range(args.warmup + args.repeats):
        planner = Planner(dynamics, goal, config)
        timer = StageTimer(device)
        instrument(planner, timer)
        start = time.perf_counter()
        result = planner.plan(current)
        wall = time.perf_counter() - start
        stages = {s: timer.seconds.get(s, 0.0) for s in STAGES[:-1]}
        stages["other"] = max(0.0, wall - sum(stages.values()))
        stats = planner.space.stats
        first = result.sample_costs[0]  # [K] the first iteration's objectives (inf: unscored or infeasible)
        run = {
            "warmup": r < args.warmup,
            "wall_s": wall,
            "stages_s": stages,
            "calls": dict(timer.calls),
            "robot_checks": stats.checked,
            "robot_feasible": stats.feasible,
            "robot_rejections": dict(stats.rejections),
            "prefiltered": stats.prefiltered,
            "prefilter_passed": stats.prefilter_passed,
            "sample_cost_spread_m": float(np.ptp(first[np.isfinite(first)])) if np.isfinite(first).any() else None,
            "cost_m": result.cost,
            "objective_m": result.objective,
            "params": result.params.tolist(),
        }
        runs.append(run)
        tag = "warmup" if run["warmup"] else f"repeat {r - args.warmup + 1}"
        parts = " ".join(f"{s} {stages[s]:.2f}" for s in STAGES)
        print(f"{tag:>9}: {wall:7.2f} s ({parts}; {stats.checked} robot checks)", file=sys.stderr, flush=True)
    timed = [r for r in runs if not r["warmup"]]
    walls = np.array([r["wall_s"] for r in timed])
    summary = {
        "median_s": float(np.median(walls)),
        "min_s": float(walls.min()),
        "per_iteration_median_s": float(np.median(walls)) / args.iterations,
        "stages_median_s": {s: float(np.median([r["stages_s"][s] for r in timed])) for s in STAGES},
        "robot_checks_median": float(np.median([r["robot_checks"] for r in timed])),
    }
    total = sum(summary["stages_median_s"].values())
    summary["stages_fraction"] = {s: v / total if total else 0.0 for s, v in summary["stages_median_s"].items()}
    return {
        "settings": {
            "dynamics": args.dynamics,
            "model": args.model if args.dynamics == "learned" else None,
            "dynamics_name": dynamics.name,
            "device": str(device),
            "grid": {"shape": list(dynamics.grid.shape), "voxel_m": dynamics.grid.voxel_m},
            "style": args.style,
            "strands": strands,
            "vertices": vertices,
            "samples": args.samples,
            "horizon": args.horizon,
            "iterations": args.iterations,
            "predictions_per_iteration": args.samples * args.horizon,
            "max_batch": getattr(dynamics, "max_batch", None),
            "seed": args.seed,
            "warmup": args.warmup,
            "repeats": args.repeats,
        },
        "machine": machine_info(device),
        "summary": summary,
        "runs": runs,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dynamics", choices=("identity", "learned"), default="learned")
    parser.add_argument("--model", default="cpu-small", help="learned weights: a shipped name or a folder")
    parser.add_argument("--device", default="cpu", help="torch device of the model and the cost: cpu, cuda, ...")
    parser.add_argument(
        "--grid", choices=("model", "cpu-small", "paper"), default="model", help="identity model's grid"
    )
    parser.add_argument("--style", default="bob_fringe", help="hairstyle of the goal and current states")
    parser.add_argument("--strands", type=int, default=None, help="strands (default: cpu-small, 200)")
    parser.add_argument("--vertices", type=int, default=None, help="vertices per strand (default: cpu-small, 32)")
    parser.add_argument("--samples", type=int, default=48, help="MPPI samples (the paper's 48)")
    parser.add_argument("--horizon", type=int, default=2, help="strokes per sequence (the paper's 2)")
    parser.add_argument("--iterations", type=int, default=1, help="MPPI iterations per plan (planner default 3)")
    parser.add_argument(
        "--max-batch", type=int, default=None, help="learned model: motions per network call (default: its 16)"
    )
    parser.add_argument("--seed", type=int, default=0, help="MPPI and current-state seed")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args()
    for name in ("samples", "horizon", "iterations", "max_batch", "repeats"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}: expected >= 1, got {getattr(args, name)}")
    report = bench(args)
    s = report["summary"]
    print(
        f"{args.dynamics} ({report['settings']['dynamics_name']}) on {args.device}, {args.samples} samples x "
        f"{args.horizon} steps x {args.iterations} iteration(s): median {s['median_s']:.2f} s, min "
        f"{s['min_s']:.2f} s; " + ", ".join(f"{k} {v * 100:.0f} %" for k, v in s["stages_fraction"].items()),
        file=sys.stderr,
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
