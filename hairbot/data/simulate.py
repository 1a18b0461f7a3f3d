"""Simulate and record one work unit (`hairbot.data.units`): sample its strokes, step its worlds in one
batched `HairSolver`, record, check and voxelize the planned states, judge the candidate transitions
(`hairbot.data.filters`) and write everything as one shard (layout: `hairbot.data.store`).

With gravity "always" (the `physical` preset) the procedural hairstyle is no equilibrium: it would sag
everywhere in the first sub-motions, which the `nonlocal_change` filter rightly removes. So each hairstyle is
first settled under gravity, no comb (`settled_hair`: once per process and style, `hairbot.sim.settle`), and
every world of its units starts from the settled state; the solver's rest shape stays the procedural one
(`hair/rest`), the settled strands are state row 0 and the shard's `settled_s` says for how long. With
scheduled gravity nothing is settled (`settled_s` 0) and the units are what they were.

A world that has recorded its last state pauses (`HairSolver.set_paused`) while the others finish. On a GPU
the recorded states can be checked and voxelized by a worker thread while the solver steps on
(`simulate_unit(record_in_thread=True)`); the shard is the same. Positions in m, head frame; times in s.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import subprocess
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hairbot.data.config import GenerateConfig, json_ready
from hairbot.data.filters import FILTERS, judge_candidates
from hairbot.data.store import SHARD_FORMAT, VERSION, ShardWriter
from hairbot.data.strokes import SampledStroke, StrokeSampler
from hairbot.data.units import UnitPlan, WorkUnit, plan_unit
from hairbot.errors import SimulationDiverged
from hairbot.hair.strands import Strands
from hairbot.hair.styles import make_hairstyle
from hairbot.head import default_head
from hairbot.sim import HairSolver, checks
from hairbot.sim.settle import SETTLE_DAMPING, SettledHair, settle_hair
from hairbot.sim.solver import DIVERGENCE_LIMIT_M
from hairbot.state.points import sample_strand_points
from hairbot.state.voxelize import voxelize_points_torch

VOXEL_BATCH = 16
"""States voxelized together (one batched `voxelize_points_torch` call)."""
MAX_QUEUED_RECORDS = 16
"""Recorded steps whose states may wait for the record thread (`simulate_unit(record_in_thread=True)`) before
the stepping waits for it: each holds a copy of the recorded worlds' positions ([S, N, 3] float32 each)."""


@dataclass
class UnitResult:
    """What `generate_unit` did: the shard's stats and wall time per stage (s)."""

    stats: dict
    timings: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=4)
def _hairstyle(style: str, strands: int, vertices: int, seed: int):
    return make_hairstyle(style, num_strands=strands, num_vertices=vertices, seed=seed)


def settled_hair(config: GenerateConfig, style: str, device: str = "cpu") -> SettledHair | None:
    """The hairstyle `style` (at the config's sizes and seed) settled under gravity for at most
    `config.settle_s_gravity` s with the config's physics, damped while settling (`SETTLE_DAMPING`), or None
    where `config.settles` is false. A function of these only (bit for bit on the CPU), so a resumed or split
    run starts its units from the same hair; computed once per process and style."""
    if not config.settles:
        return None
    return _settled(style, config.strands, config.vertices, config.seed, config.sim, config.settle_s_gravity, device)


@functools.lru_cache(maxsize=4)
def _settled(style: str, strands: int, vertices: int, seed: int, sim, max_s: float, device: str) -> SettledHair:
    hair = _hairstyle(style, strands, vertices, seed)
    return settle_hair(
        hair.positions,
        sim,
        twist_gap=hair.twist_gap,
        device=device,
        max_s=max_s,
        damping=min(sim.damping, SETTLE_DAMPING),
    )


def sample_unit(config: GenerateConfig, unit: WorkUnit) -> tuple[Strands, list[SampledStroke], UnitPlan]:
    """A unit's hairstyle, its sampled strokes (robot-checked) and their layout in time: a function of the
    config and the unit only."""
    hair = _hairstyle(unit.style, config.strands, config.vertices, config.seed)
    sampler = StrokeSampler(
        config.sampler, hair.positions.astype(np.float32), config.sim.dt, tool_path=config.tool_path
    )
    rng = unit.rng(config.seed, 0)
    strokes = [sampler.sample(rng) for _ in range(unit.motions)]
    return hair, strokes, plan_unit(strokes, config)


def unit_solver(config: GenerateConfig, plan: UnitPlan, hair: Strands, device: str) -> HairSolver:
    """The batched solver of a unit's worlds, at rest (with gravity "always": every world in the settled
    state, `settled_hair`), its combs parked where they start."""
    rest = np.repeat(hair.positions.astype(np.float32)[None], plan.worlds, axis=0)
    solver = HairSolver(rest, config.sim, twist_gap=hair.twist_gap, device=device)
    settled = settled_hair(config, hair.style, device)
    if settled is not None:
        solver.set_state(settled.state_for(plan.worlds))
    solver.set_tool(plan.tool_tip[:, 0], plan.tool_axis[:, 0], active=False, teleport=True)
    return solver


def step_unit(solver: HairSolver, plan: UnitPlan) -> Iterator[tuple[int, int | None]]:
    """Step a unit's solver through its plan, yielding (step, the world that diverged in it or None) after
    each step. A world past its last recorded state has nothing left to give: it pauses, so it stops costing
    solver time."""
    last_step = plan.world_steps
    for step in range(1, plan.steps + 1):
        solver.set_paused(last_step < step)
        solver.set_tool(plan.tool_tip[:, step], plan.tool_axis[:, step], active=plan.tool_active[:, step])
        try:
            solver.step()
        except SimulationDiverged as exc:  # raised after the step: the other worlds go on
            yield step, exc.world
            continue
        yield step, None


def generate_unit(
    config: GenerateConfig,
    unit: WorkUnit,
    root: str | Path,
    *,
    device: str = "cpu",
    on_transitions: Callable[[int], None] | None = None,
) -> UnitResult:
    """Sample, simulate, voxelize, filter and write one work unit as a complete shard under root.
    on_transitions(n) is called as n more candidate transitions have been simulated."""
    return finish_unit(config, simulate_unit(config, unit, root, device=device, on_transitions=on_transitions), device)


@dataclass
class SimulatedUnit:
    """A unit simulated, its states checked and voxelized into its open shard: `finish_unit` filters the
    candidates, writes the rest and commits it."""

    unit: WorkUnit
    strokes: list[SampledStroke]
    plan: UnitPlan
    rest: np.ndarray  # [S, N, 3] float32 m, head frame: the solver's rest shape (the procedural hairstyle)
    settled_s: float  # s the hair settled under gravity before the first stroke (0: it starts at rest)
    sim: RecordedStates
    writer: ShardWriter
    timings: dict[str, float]


def simulate_unit(
    config: GenerateConfig,
    unit: WorkUnit,
    root: str | Path,
    *,
    device: str = "cpu",
    on_transitions: Callable[[int], None] | None = None,
    sampled: Future | None = None,
    record_in_thread: bool = False,
) -> SimulatedUnit:
    """The first part of `generate_unit`: sample (or wait for `sampled`, the unit's `sample_unit` already
    under way: the "sample" time is then the wait), simulate, check and voxelize the states (with
    `record_in_thread`, in a worker thread while the solver steps on: the same shard)."""
    timings: dict[str, float] = {}
    clock = time.perf_counter()
    hair, strokes, plan = sampled.result() if sampled is not None else sample_unit(config, unit)
    rest = hair.positions.astype(np.float32)
    timings["sample"] = time.perf_counter() - clock
    clock = time.perf_counter()
    settled = settled_hair(config, unit.style, device)  # (the units of a style after its first: cached)
    timings["settle"] = time.perf_counter() - clock
    ends_at = np.bincount(
        plan.stroke_rows[plan.transitions[:, 0], plan.transitions[:, 2] + 1], minlength=plan.num_states
    )  # candidate transitions completed by each state
    writer = ShardWriter(root, unit.name)
    with writer:  # removes the temporary shard if the simulation fails
        sim = _simulate(
            config, unit, plan, hair, settled, writer, device, ends_at, on_transitions, timings, record_in_thread
        )
    return SimulatedUnit(unit, strokes, plan, rest, 0.0 if settled is None else settled.seconds, sim, writer, timings)


def finish_unit(config: GenerateConfig, done: SimulatedUnit, device: str = "cpu") -> UnitResult:
    """The second part of `generate_unit`: filter, write and commit the shard."""
    unit, plan, writer, timings = done.unit, done.plan, done.writer, done.timings
    with writer:
        clock = time.perf_counter()
        stats = _write_unit(config, unit, plan, done.strokes, done.rest, done.sim, writer, device)
        writer.commit(
            {
                "format": SHARD_FORMAT,
                "version": VERSION,
                "unit": unit.to_dict(),
                "seed": config.seed,
                "sim": json_ready(dataclasses.asdict(config.sim)),
                "settled_s": float(done.settled_s),
                "code_version": code_version(),
                "device": device,
                "robot": robot_setup(),
                "stats": stats,
                "filter_names": list(FILTERS),
                "strokes": [
                    json_ready(
                        {
                            **s.params,
                            "world": int(plan.stroke_world[j]),
                            "motion": unit.first_motion + j,
                            "rejections": list(s.rejections),
                        }
                    )
                    for j, s in enumerate(done.strokes)
                ],
            }
        )
        timings["write"] = time.perf_counter() - clock
    return UnitResult(stats=stats, timings=timings)


@dataclass
class RecordedStates:
    """What a unit's simulation recorded (the voxel grids go straight into the shard): M states, W worlds."""

    displacement: np.ndarray  # [M, S, N, 3] float16 m, state - rest (row 0: the start, settled or at rest)
    valid: np.ndarray  # [M] bool, finite and within the divergence limit
    stretch: np.ndarray  # [M], largest |segment length / rest length - 1| (inf: invalid)
    penetration: np.ndarray  # [M] m, deepest free vertex inside the head (inf: invalid)
    force: np.ndarray  # [W, steps + 1] N, |hair force on the comb| over step k-1 -> k
    diverged_step: np.ndarray  # [W], first step the solver reported the world diverged (large: never)


def _simulate(
    config, unit, plan, hair, settled, writer, device, ends_at, on_transitions, timings, record_in_thread: bool
) -> RecordedStates:
    """Run the unit's worlds from the rest shape or the `settled` hair, record and voxelize the planned states
    (written into the shard as they come; `record_in_thread`: by a worker thread, in order, while the solver
    steps on)."""
    rest = hair.positions.astype(np.float32)
    start = rest if settled is None else settled.positions  # [S, N, 3] m: every world's hair at step 0
    head = default_head()
    W, M = plan.worlds, plan.num_states
    S, N = rest.shape[:2]
    X, Y, Z = config.grid.shape
    occupancy = writer.create("states/occupancy", (M, X, Y, Z), "bool", chunks=(1, X, Y, Z))
    orientation = writer.create("states/orientation", (M, X, Y, Z, 3), "float16", chunks=(1, X, Y, Z, 3))
    pinned = config.sim.pinned_vertices
    out = RecordedStates(
        displacement=np.zeros((M, S, N, 3), np.float16),
        valid=np.ones(M, bool),
        stretch=np.zeros(M),
        penetration=np.zeros(M),
        force=np.zeros((W, plan.steps + 1)),
        diverged_step=np.full(W, np.iinfo(np.int64).max),
    )
    out.displacement[0] = (start - rest).astype(np.float16)
    out.stretch[0] = checks.max_stretch(start, rest)
    out.penetration[0] = checks.head_penetration(head, start, pinned)
    voxelizer = _Voxelizer(config, unit, device, occupancy, orientation)
    voxelizer.add(0, start)
    record: dict[int, list[int]] = {}
    for r in range(1, M):
        record.setdefault(int(plan.state_step[r]), []).append(r)

    record_time = 0.0

    def record_states(step: int, x: dict[int, np.ndarray]) -> None:
        nonlocal record_time
        clock, voxelized = time.perf_counter(), voxelizer.seconds
        for r in record[step]:
            xw = x[int(plan.state_world[r])]
            finite = bool(np.isfinite(xw).all()) and float(np.abs(xw).max()) < DIVERGENCE_LIMIT_M
            out.valid[r] = finite
            out.displacement[r] = (xw - rest).astype(np.float16)
            if finite:
                out.stretch[r] = checks.max_stretch(xw, rest)
                out.penetration[r] = checks.head_penetration(head, xw, pinned)
                voxelizer.add(r, xw)
            else:
                out.stretch[r] = out.penetration[r] = np.inf
            if on_transitions is not None and ends_at[r]:
                on_transitions(int(ends_at[r]))
        record_time += time.perf_counter() - clock - (voxelizer.seconds - voxelized)

    clock, voxelized = time.perf_counter(), voxelizer.seconds
    solver = unit_solver(config, plan, hair, device)
    with ThreadPoolExecutor(1, "record") if record_in_thread else contextlib.nullcontext() as recorder:
        queued: collections.deque[Future] = collections.deque()
        for step, diverged in step_unit(solver, plan):
            if diverged is not None:
                out.diverged_step[diverged] = min(out.diverged_step[diverged], step)
            out.force[:, step] = np.linalg.norm(solver.tool_force(), axis=1)
            if step in record:
                worlds = sorted({int(plan.state_world[r]) for r in record[step]})  # usually one: copy only those
                x = dict(zip(worlds, solver.positions("head", worlds)))
                if recorder is None:
                    record_states(step, x)
                else:
                    queued.append(recorder.submit(record_states, step, x))
                    while len(queued) > MAX_QUEUED_RECORDS or (queued and queued[0].done()):
                        queued.popleft().result()  # (raises the worker's error here)
        for job in queued:
            job.result()
    voxelizer.flush()
    wall = time.perf_counter() - clock
    # In a thread the host stages overlap the stepping: "simulate" is then the unit's whole simulation time.
    host = 0.0 if record_in_thread else record_time + voxelizer.seconds - voxelized
    timings["simulate"] = wall - host  # stepping, and copying the recorded states off the device
    timings["record"] = record_time  # the states' checks (stretch, head penetration) and displacements
    timings["voxelize"] = voxelizer.seconds
    return out


class _Voxelizer:
    """Buffers states and voxelizes them VOXEL_BATCH at a time on the device, writing each into its row."""

    def __init__(self, config: GenerateConfig, unit: WorkUnit, device: str, occupancy, orientation):
        self.config, self.unit = config, unit
        self.device = torch.device(device)
        self.occupancy, self.orientation = occupancy, orientation
        self.rows: list[int] = []
        self.points: list[tuple[np.ndarray, np.ndarray]] = []
        self.seconds = 0.0

    def add(self, row: int, positions: np.ndarray) -> None:
        clock = time.perf_counter()
        xyz, dirs = sample_strand_points(positions, self.config.voxel_points, self.unit.rng(self.config.seed, 1, row))
        self.rows.append(row)
        self.points.append((xyz, dirs))
        self.seconds += time.perf_counter() - clock
        if len(self.rows) >= VOXEL_BATCH:
            self.flush()

    def flush(self) -> None:
        if not self.rows:
            return
        clock = time.perf_counter()
        count = max(len(p[0]) for p in self.points)
        xyz = np.zeros((len(self.rows), count, 3), np.float32)
        dirs = np.ones((len(self.rows), count, 3), np.float32)
        valid = np.zeros((len(self.rows), count), bool)
        for i, (p, d) in enumerate(self.points):
            xyz[i, : len(p)], dirs[i, : len(p)], valid[i, : len(p)] = p, d, True
        state = voxelize_points_torch(
            torch.from_numpy(xyz),
            torch.from_numpy(dirs),
            self.config.grid,
            valid=torch.from_numpy(valid),
            device=self.device,
        )
        occ = state.occupancy.cpu().numpy()
        ori = state.orientation.to(torch.float16).cpu().numpy()
        for i, r in enumerate(self.rows):
            self.occupancy[r] = occ[i]
            self.orientation[r] = ori[i]
        self.rows, self.points = [], []
        self.seconds += time.perf_counter() - clock


def _write_unit(
    config: GenerateConfig,
    unit: WorkUnit,
    plan: UnitPlan,
    strokes: list[SampledStroke],
    rest: np.ndarray,
    sim: RecordedStates,
    writer: ShardWriter,
    device: str,
) -> dict:
    """Transitions with their filter verdicts (their distances computed on `device`), the other arrays, and
    the stats."""
    S, N = rest.shape[:2]
    candidates = judge_candidates(config, plan, rest, sim, device)
    reason = candidates.reason

    i32 = lambda a: np.asarray(a, dtype=np.int32)  # noqa: E731
    f32 = lambda a: np.asarray(a, dtype=np.float32)  # noqa: E731
    writer.write("hair/rest", rest)
    writer.write("states/displacement", sim.displacement, chunks=(1, S, N, 3))
    for name, values in (
        ("world", plan.state_world),
        ("stroke", plan.state_stroke),
        ("boundary", plan.state_boundary),
        ("step", plan.state_step),
    ):
        writer.write(f"states/{name}", i32(values))
    writer.write("states/valid", sim.valid)
    writer.write("states/stretch", f32(sim.stretch))
    writer.write("states/penetration_m", f32(sim.penetration))
    for name, values in candidates.columns.items():
        writer.write(f"transitions/{name}", i32(values))
    writer.write("transitions/duration_s", f32(candidates.duration_s))
    writer.write("transitions/key_tips", f32(candidates.key_tips))
    writer.write("transitions/key_axes", f32(candidates.key_axes))
    writer.write("transitions/max_force_n", f32(candidates.max_force_n))
    writer.write("transitions/reason", reason)
    writer.write("strokes/world", i32(plan.stroke_world))
    writer.write("strokes/start_step", i32(plan.stroke_start))
    writer.write("strokes/active_steps", i32(plan.stroke_active))
    writer.write("strokes/tips", f32(np.stack([s.stroke.tips for s in strokes])))
    writer.write("strokes/axes", f32(np.stack([s.stroke.axes for s in strokes])))
    writer.write("tool/tip", f32(plan.tool_tip))
    writer.write("tool/axis", f32(plan.tool_axis))
    writer.write("tool/active", plan.tool_active)
    writer.write("tool/force_n", f32(sim.force))

    rejected: dict[str, int] = {}
    for s in strokes:
        for r in s.rejections:
            rejected[r] = rejected.get(r, 0) + 1
    return {
        "strokes": len(strokes),
        "states": plan.num_states,
        "valid_states": int(sim.valid.sum()),
        "candidates": len(reason),
        "transitions": int((reason == 0).sum()),
        "filtered": {name: int((reason == k + 1).sum()) for k, name in enumerate(FILTERS)},
        "rejected_strokes": dict(sorted(rejected.items())),
    }


@functools.cache
def code_version() -> dict:
    """hairbot's version and, in a git checkout, the commit and whether tracked files differ from it."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        out: dict = {"hairbot": version("hairbot")}
    except PackageNotFoundError:
        out = {}
    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return out
    if commit.returncode == 0:
        out["git_commit"] = commit.stdout.strip()
        out["git_dirty"] = bool(status.stdout.strip()) if status.returncode == 0 else None
    return out


@functools.cache
def robot_setup() -> dict:
    """What the robot check depended on: the planner's default `PlanConfig` and the arm base in the head frame."""
    from hairbot.robot import PlanConfig, default_robot

    return json_ready({"plan_config": dataclasses.asdict(PlanConfig()), "T_head_base": default_robot().T_head_base})
