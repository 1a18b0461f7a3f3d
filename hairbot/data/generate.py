"""Generation of the synthetic combing dataset: work units, batched simulation, filtering, the report.

Paper, Experiments > "Data" and appendix "Data Processing": per training hairstyle about 1K random combing
motions rolled out in simulation, intermediate states and sub-motions recorded, low-quality samples filtered
(10K training transitions); 7 unseen styles give the test transitions; the states also serve the state-space
pre-training. Each state is voxelized as in the paper (dense oriented points -> 50K -> 64 x 64 x 128 grid).

Work unit = (style, unit index): `GenerateConfig.worlds` hair worlds x `strokes_per_world` strokes of one style,
simulated together by one batched `HairSolver` (one set of kernel launches per step for all worlds). Its
strokes come from a generator seeded by (seed, crc32(style), unit index), so a unit's content depends on
nothing else: not on the other styles, the shard assignment, or what ran before it in the process.

In a unit, each world combs its strokes one after another (the hair is not reset between them, so later
strokes start from messed states); a world that has recorded its last state pauses (`HairSolver.set_paused`)
while the others finish. A stroke's tool track (`hairbot.data.strokes`) is split in time into
`segments` equal sub-motions; the last one also holds `settle_s` of rest after the comb has left. The states at
the segment boundaries are recorded, and every run of 1..`max_span` consecutive segments is a candidate
transition (state before, sub-motion, state after): 4 segments, span 4 -> 10 candidates per stroke.

Filters (`FILTERS`, in order; a candidate is removed by the first that applies and counted under its name):
    diverged           the simulation produced non-finite or runaway positions in either state or in between
    excessive_stretch  a segment of either state is longer or shorter than at rest by > max_stretch
    head_penetration   a free vertex of either state lies deeper than max_head_penetration_m inside the head
    no_contact         the hair's force on the comb stayed below min_contact_force_n for the whole sub-motion
    excessive_force    the hair's force on the comb exceeded max_force_n (the safety layer's hair-force limit)
    small_change       fewer than max(1, ceil(min_moved_fraction * S)) strands moved more than moved_m
    nonlocal_change    more than max_far_moved_fraction * S strands that were still at rest (never disturbed:
                       within the gravity threshold of their rest shape) started moving although every vertex
                       of theirs was farther than far_m from the comb's path in the stroke so far (from its
                       start to the end of the sub-motion): a cascade through the gravity scheduling and
                       inter-strand contacts rather than combing (the paper's dynamics is about the near-motion
                       region). Strands the comb moved in an earlier sub-motion and that are still settling,
                       or that their settling neighbours push, are not a cascade and do not count.
Removed candidates stay in the shard, marked (`transitions/reason`); loaders serve the kept ones.

Command line (`hairbot data generate`, see hairbot/commands/data.py):

    hairbot data generate --preset cpu-small --styles long_straight_middle,pixie --motions 20 --out DIR
    hairbot data generate --preset paper --styles train --motions 1000 --out DIR --device cuda:0

Scale-out: units are independent, so workers only need disjoint unit sets and a shared folder. A worker takes
every unit k (in manifest order) with k % n == i, for `--shard i/n`, or, without --shard, i = $RANK and
n = $WORLD_SIZE (set by torchrun; `--device cuda` then means cuda:$LOCAL_RANK). No process group is formed.

    # 8 GPUs of one machine
    torchrun --standalone --nproc-per-node 8 --no-python \
        hairbot data generate --preset paper --styles train --motions 1000 --out /data/combing --device cuda
    # 4 machines x 8 GPUs, a shared file system at /data (run on every machine, NODE = 0..3)
    torchrun --nnodes 4 --node-rank $NODE --nproc-per-node 8 --rdzv-backend c10d \
        --rdzv-endpoint $HEAD_NODE:29500 --no-python \
        hairbot data generate --preset paper --styles train --motions 1000 --out /data/combing --device cuda
    # any scheduler without torchrun (e.g. SLURM): one process per worker
    srun -n 32 bash -c 'hairbot data generate ... --shard $SLURM_PROCID/$SLURM_NTASKS --device cuda:$SLURM_LOCALID'

On a GPU the host's work runs alongside the solver, in threads: the recorded states are checked and voxelized
while the solver steps on, the next unit's strokes are sampled and the last unit written while a unit
simulates (`generate_dataset(pipelined=...)`; the shards are the same).

Rerunning the same command resumes: complete shards are skipped, interrupted ones redone from scratch. On the
CPU a resumed or split run is byte-identical to an uninterrupted one (tested); on CUDA the solver's and the
voxelizer's float atomics make a redone unit equal only up to round-off.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import math
import os
import subprocess
import sys
import time
import warnings
import zlib
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hairbot.errors import ConfigError, SimulationDiverged
from hairbot.data.store import (
    FORMAT, MANIFEST, REPORT, SHARD_FORMAT, VERSION, ShardWriter, complete_shards, dataset_info, read_manifest,
    write_json,
)
from hairbot.data.strokes import SampledStroke, StrokeSampler, StrokeSamplerConfig, ToolPath
from hairbot.hair.strands import Strands
from hairbot.hair.styles import STYLE_NAMES, TRAIN_STYLES, UNSEEN_STYLES, make_hairstyle, style_split
from hairbot.head import default_head
from hairbot.sim import HairSolver, SimConfig, checks
from hairbot.sim.config import PRESET_SIZES
from hairbot.sim.solver import DIVERGENCE_LIMIT_M
from hairbot.state.grid import GridConfig
from hairbot.state.motion import distance_to_tool_path
from hairbot.state.points import VOXEL_POINTS, sample_strand_points
from hairbot.state.voxelize import voxelize_points_torch
from hairbot.stroke import Stroke, key_poses_from_track

FILTERS = ("diverged", "excessive_stretch", "head_penetration", "no_contact", "excessive_force", "small_change",
           "nonlocal_change")
"""Named filter criteria, in the order they are applied (`transitions/reason` r > 0 is FILTERS[r - 1])."""
VOXEL_BATCH = 16
"""States voxelized together (one batched `voxelize_points_torch` call)."""
MAX_QUEUED_RECORDS = 16
"""Recorded steps whose states may wait for the record thread (`simulate_unit(record_in_thread=True)`) before
the stepping waits for it: at paper scale a world's state is 2.4 MB."""
STYLE_GROUPS = {"train": TRAIN_STYLES, "unseen": UNSEEN_STYLES, "all": STYLE_NAMES}
"""Names `--styles` accepts for whole splits."""


@dataclass(kw_only=True)
class FilterConfig:
    """Thresholds of the named filter criteria (see the module docstring)."""

    max_stretch: float = 0.05
    """excessive_stretch: largest |segment length / rest length - 1| allowed in either state."""
    max_head_penetration_m: float = 0.003
    """head_penetration: deepest free vertex allowed inside the head, m."""
    min_contact_force_n: float = 1e-5
    """no_contact: the largest hair force on the comb over the sub-motion must reach this, N (the solver reports
    exactly 0 without contact; the force scales with the strand count, `SimConfig.force_linear_density`)."""
    max_force_n: float = 10.0
    """excessive_force: largest hair force on the comb allowed, N (the safety layer's max_hair_force_n)."""
    moved_m: float = 0.002
    """small_change: a strand moved when one of its vertices moved farther than this between the states, m."""
    min_moved_fraction: float = 0.005
    """small_change: at least max(1, ceil(this * strands)) strands must move."""
    far_m: float = 0.05
    """nonlocal_change: a strand is far from the motion when all its vertices are farther than this from the
    comb's path (its centre line from the stroke's start to the end of the sub-motion), m."""
    max_far_moved_fraction: float = 0.25
    """nonlocal_change: at most this fraction of all strands may start moving while far from the motion."""

    def validate(self) -> "FilterConfig":
        for name in ("max_stretch", "max_head_penetration_m", "min_contact_force_n", "max_force_n", "moved_m",
                     "far_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"FilterConfig.{name}: expected a finite number >= 0, received {value!r}")
        for name in ("min_moved_fraction", "max_far_moved_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"FilterConfig.{name}: expected in [0, 1], received {value!r}")
        return self


@dataclass(kw_only=True)
class GenerateConfig:
    """Everything that determines a dataset's content (the manifest stores it; a resume must match it)."""

    styles: tuple[str, ...]
    """Hairstyle presets; each belongs to the split `hairbot.hair.styles.style_split` gives it."""
    motions: int
    """Strokes per style (each yields `segments` sub-motions)."""
    seed: int = 0
    """Root seed: strokes, point down-sampling and the hairstyles' growth all derive from it."""
    preset: str = "cpu-small"
    """Simulator preset the sizes and `sim` came from (a label; `sim`, `strands` and `vertices` rule)."""
    sim: SimConfig = field(default_factory=lambda: SimConfig.preset("cpu-small"))
    """Simulator parameters."""
    strands: int = PRESET_SIZES["cpu-small"][0]
    """Strands per hairstyle."""
    vertices: int = PRESET_SIZES["cpu-small"][1]
    """Vertices per strand."""
    worlds: int = 8
    """Hair worlds simulated together in one work unit (one batched solver)."""
    strokes_per_world: int = 2
    """Strokes each world combs in a row (a unit holds worlds x strokes_per_world strokes)."""
    segments: int = 4
    """Sub-motions per stroke, equal in time."""
    max_span: int = 4
    """Longest candidate transition, in consecutive segments (1: single segments only)."""
    settle_s: float = 0.3
    """Rest after each stroke, s, part of its last sub-motion."""
    tool_path: ToolPath = "arm"
    """'arm': the hair follows the checked arm trajectory's tool poses; 'stroke': the sampled stroke's
    (`--kinematic-only`; both pass the same robot check)."""
    sampler: StrokeSamplerConfig = field(default_factory=StrokeSamplerConfig)
    """Stroke distributions."""
    filters: FilterConfig = field(default_factory=FilterConfig)
    """Filter thresholds."""
    grid: GridConfig = field(default_factory=GridConfig)
    """Voxel grid of the states."""
    voxel_points: int = VOXEL_POINTS
    """Oriented points each state is down-sampled to before voxelization (paper: 50K)."""
    key_poses: int = 16
    """Tool poses stored per transition, uniform in time (the paper's K)."""

    def validate(self) -> "GenerateConfig":
        def need(ok: bool, name: str, expected: str) -> None:
            if not ok:
                raise ConfigError(f"GenerateConfig.{name}: expected {expected}, received {getattr(self, name)!r}")

        need(len(self.styles) > 0 and len(set(self.styles)) == len(self.styles), "styles",
             "a non-empty tuple of distinct hairstyle names")
        for s in self.styles:
            style_split(s)  # raises ConfigError listing the valid names
        need(self.motions >= 1, "motions", ">= 1")
        need(self.seed >= 0, "seed", ">= 0")
        need(self.strands >= 1, "strands", ">= 1")
        need(self.vertices >= 3, "vertices", ">= 3")
        need(self.worlds >= 1, "worlds", ">= 1")
        need(self.strokes_per_world >= 1, "strokes_per_world", ">= 1")
        need(self.segments >= 1, "segments", ">= 1")
        need(1 <= self.max_span <= self.segments, "max_span", f"in [1, segments = {self.segments}]")
        need(math.isfinite(self.settle_s) and self.settle_s >= 0, "settle_s", ">= 0 s")
        need(self.tool_path in ("arm", "stroke"), "tool_path", "'arm' or 'stroke'")
        need(self.voxel_points >= 1, "voxel_points", ">= 1")
        need(self.key_poses >= 2, "key_poses", ">= 2")
        self.sim.validate()
        self.sampler.validate()
        self.filters.validate()
        self.grid.validate()
        return self

    @property
    def spans_per_stroke(self) -> int:
        """Candidate transitions per stroke: runs of 1..max_span of the `segments` segments."""
        return sum(self.segments - k + 1 for k in range(1, self.max_span + 1))

    @property
    def motions_per_unit(self) -> int:
        return self.worlds * self.strokes_per_world

    def to_dict(self) -> dict:
        """JSON-ready nested dict (tuples become lists)."""
        return json_ready(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping) -> "GenerateConfig":
        """Inverse of `to_dict`; unknown keys raise ConfigError naming the valid ones."""
        values = dict(data)
        nested = {"sim": SimConfig, "sampler": StrokeSamplerConfig, "filters": FilterConfig, "grid": GridConfig}
        for key, kind in nested.items():
            if key in values and isinstance(values[key], Mapping):
                values[key] = _build(kind, values[key], f"GenerateConfig.{key}")
        return _build(cls, values, "GenerateConfig").validate()


def preset_config(preset: str, *, styles: tuple[str, ...], motions: int, **overrides) -> GenerateConfig:
    """A config for a simulator preset: its `SimConfig` and strand sizes (`PRESET_SIZES`); `overrides` set
    any other GenerateConfig field (nested configs as dicts merge into the preset's)."""
    if preset not in PRESET_SIZES:
        raise ConfigError(f"unknown preset {preset!r}; valid: {', '.join(PRESET_SIZES)}")
    strands, vertices = PRESET_SIZES[preset]
    base = GenerateConfig(styles=tuple(styles), motions=motions, preset=preset, sim=SimConfig.preset(preset),
                          strands=strands, vertices=vertices, worlds=8 if preset == "cpu-small" else 32)
    return GenerateConfig.from_dict(_merge(base.to_dict(), json_ready(dict(overrides))))


def parse_styles(text: str) -> tuple[str, ...]:
    """'a,b' or a split name ('train', 'unseen', 'all') -> style names."""
    names: list[str] = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        names.extend(STYLE_GROUPS.get(part, (part,)))
    if not names:
        raise ConfigError(f"--styles: expected comma-separated style names or one of {sorted(STYLE_GROUPS)}, "
                          f"received {text!r}")
    return tuple(dict.fromkeys(names))


# ------------------------------------------------------------------------------------------------- units
@dataclass(frozen=True)
class WorkUnit:
    """One shard: strokes first_motion .. first_motion + motions - 1 of one style."""

    style: str
    index: int
    first_motion: int
    motions: int

    @property
    def name(self) -> str:
        return f"{self.style}-{self.index:04d}"

    @property
    def split(self) -> str:
        return style_split(self.style)

    def rng(self, seed: int, stream: int, *more: int) -> np.random.Generator:
        """Generator of one random stream of this unit (0: strokes, 1: point down-sampling of state `more`)."""
        return np.random.default_rng([seed, zlib.crc32(self.style.encode()), self.index, stream, *more])

    def to_dict(self) -> dict:
        return {"name": self.name, "style": self.style, "split": self.split, "index": self.index,
                "first_motion": self.first_motion, "motions": self.motions}


def work_units(config: GenerateConfig) -> list[WorkUnit]:
    """All units of a dataset, styles in config order, motions_per_unit strokes each (the last one fewer)."""
    per = config.motions_per_unit
    return [
        WorkUnit(style=s, index=k, first_motion=k * per, motions=min(per, config.motions - k * per))
        for s in config.styles
        for k in range(math.ceil(config.motions / per))
    ]


def parse_shard(text: str) -> tuple[int, int]:
    """'i/n' -> (i, n) with 0 <= i < n."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ConfigError(f"--shard: expected i/n (e.g. 0/4), received {text!r}") from None
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"--shard: expected 0 <= i < n, received {text!r}")
    return i, n


def resolve_shard(text: str | None, environ: Mapping[str, str] = os.environ) -> tuple[int, int]:
    """The worker's (i, n): --shard if given, else torchrun's RANK / WORLD_SIZE, else (0, 1)."""
    if text is not None:
        return parse_shard(text)
    if "WORLD_SIZE" in environ:
        return parse_shard(f"{environ.get('RANK', '0')}/{environ['WORLD_SIZE']}")
    return 0, 1


def resolve_device(device: str, environ: Mapping[str, str] = os.environ) -> str:
    """'cuda' -> 'cuda:$LOCAL_RANK' (0 without it); other names unchanged."""
    return f"cuda:{environ.get('LOCAL_RANK', '0')}" if device == "cuda" else device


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
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10)
        status = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10)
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

    return json_ready({"plan_config": dataclasses.asdict(PlanConfig()),
                       "T_head_base": default_robot().T_head_base})


# ------------------------------------------------------------------------------------------ unit plan
@dataclass
class UnitPlan:
    """When and where every stroke runs in a unit, which states are recorded, which transitions they form.

    Steps are the solver's: state at step s = after s steps. Row 0 is the rest state shared by all worlds.
    """

    worlds: int
    steps: int
    stroke_world: np.ndarray  # [E] int
    stroke_start: np.ndarray  # [E] int, step at which the comb is at its first pose
    stroke_active: np.ndarray  # [E] int, steps with the comb in the scene
    stroke_rows: np.ndarray  # [E, segments + 1] int, state rows at the segment boundaries
    state_world: np.ndarray  # [M] int (-1: rest)
    state_stroke: np.ndarray  # [M] int (-1: rest)
    state_boundary: np.ndarray  # [M] int
    state_step: np.ndarray  # [M] int
    tool_tip: np.ndarray  # [W, steps + 1, 3] m
    tool_axis: np.ndarray  # [W, steps + 1, 3]
    tool_active: np.ndarray  # [W, steps + 1] bool
    transitions: np.ndarray  # [T, 3] int: stroke, first segment, last segment (inclusive)

    @property
    def num_states(self) -> int:
        return len(self.state_step)

    @property
    def world_steps(self) -> np.ndarray:
        """[W] int: the steps each world is simulated for, up to its last recorded state (then it pauses)."""
        return last_recorded_steps(self.state_world, self.state_step, self.worlds)


def last_recorded_steps(state_world: np.ndarray, state_step: np.ndarray, worlds: int) -> np.ndarray:
    """[W] int: each world's last recorded step, from a unit's state table (rest row: world -1)."""
    last = np.zeros(worlds, dtype=np.int64)
    np.maximum.at(last, state_world[state_world >= 0], state_step[state_world >= 0])
    return last


def plan_unit(strokes: list[SampledStroke], config: GenerateConfig) -> UnitPlan:
    """Assign strokes to worlds (longest first onto the least loaded world, so the batch ends early), lay them
    out in time, and enumerate states and candidate transitions. Deterministic in the stroke list."""
    dt = config.sim.dt
    settle = int(round(config.settle_s / dt))
    active = np.array([len(s.tool_tips) - 1 for s in strokes])
    if (active < config.segments).any():
        raise ConfigError(f"GenerateConfig.segments: a stroke of {int(active.min())} steps cannot be split into "
                          f"{config.segments} sub-motions; lower segments or slow the strokes")
    worlds = min(config.worlds, len(strokes))
    load = np.zeros(worlds, dtype=np.int64)
    stroke_world = np.zeros(len(strokes), dtype=np.int64)
    for j in sorted(range(len(strokes)), key=lambda j: (-active[j], j)):
        w = int(np.argmin(load))
        stroke_world[j] = w
        load[w] += active[j] + settle
    steps = int(load.max())

    starts = np.zeros(len(strokes), dtype=np.int64)
    boundaries = np.zeros((len(strokes), config.segments + 1), dtype=np.int64)
    tip = np.zeros((worlds, steps + 1, 3))
    axis = np.zeros((worlds, steps + 1, 3))
    on = np.zeros((worlds, steps + 1), dtype=bool)
    for w in range(worlds):
        mine = np.flatnonzero(stroke_world == w)  # in motion order
        clock = 0
        tip[w], axis[w] = strokes[mine[0]].tool_tips[0], strokes[mine[0]].tool_axes[0]
        for n, j in enumerate(mine):
            s, a = strokes[j], active[j]
            starts[j] = clock
            tip[w, clock : clock + a + 1], axis[w, clock : clock + a + 1] = s.tool_tips, s.tool_axes
            on[w, clock + 1 : clock + a + 1] = True
            # Parked (out of the scene) where the next stroke starts, or where this one ended.
            parked, k = (strokes[mine[n + 1]], 0) if n + 1 < len(mine) else (s, -1)
            tip[w, clock + a + 1 :], axis[w, clock + a + 1 :] = parked.tool_tips[k], parked.tool_axes[k]
            boundaries[j, :-1] = clock + np.round(np.arange(config.segments) * a / config.segments).astype(np.int64)
            boundaries[j, -1] = clock + a + settle
            clock += a + settle

    # States: the rest state, then every stroke's boundaries 1..segments, ordered by (step, world).
    records = sorted((int(boundaries[j, b]), int(stroke_world[j]), j, b)
                     for j in range(len(strokes)) for b in range(1, config.segments + 1))
    rows = np.zeros((len(strokes), config.segments + 1), dtype=np.int64)
    for r, (_, _, j, b) in enumerate(records, start=1):
        rows[j, b] = r
    for w in range(worlds):
        mine = np.flatnonzero(stroke_world == w)
        for prev, j in zip(mine[:-1], mine[1:]):
            rows[j, 0] = rows[prev, -1]
    transitions = np.array([(j, a, b - 1) for j in range(len(strokes)) for a in range(config.segments)
                            for b in range(a + 1, min(config.segments, a + config.max_span) + 1)], dtype=np.int64)
    return UnitPlan(
        worlds=worlds, steps=steps, stroke_world=stroke_world, stroke_start=starts, stroke_active=active,
        stroke_rows=rows,
        state_world=np.array([-1] + [r[1] for r in records]), state_stroke=np.array([-1] + [r[2] for r in records]),
        state_boundary=np.array([0] + [r[3] for r in records]), state_step=np.array([0] + [r[0] for r in records]),
        tool_tip=tip, tool_axis=axis / np.linalg.norm(axis, axis=-1, keepdims=True), tool_active=on,
        transitions=transitions,
    )


# -------------------------------------------------------------------------------------------- one unit
@dataclass
class UnitResult:
    """What `generate_unit` did: the shard's stats and wall time per stage (s)."""

    stats: dict
    timings: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=4)
def _hairstyle(style: str, strands: int, vertices: int, seed: int):
    return make_hairstyle(style, num_strands=strands, num_vertices=vertices, seed=seed)


def sample_unit(config: GenerateConfig, unit: WorkUnit) -> tuple[Strands, list[SampledStroke], UnitPlan]:
    """A unit's hairstyle, its sampled strokes (robot-checked) and their layout in time: a function of the
    config and the unit only."""
    hair = _hairstyle(unit.style, config.strands, config.vertices, config.seed)
    sampler = StrokeSampler(config.sampler, hair.positions.astype(np.float32), config.sim.dt,
                            tool_path=config.tool_path)
    rng = unit.rng(config.seed, 0)
    strokes = [sampler.sample(rng) for _ in range(unit.motions)]
    return hair, strokes, plan_unit(strokes, config)


def unit_solver(config: GenerateConfig, plan: UnitPlan, hair: Strands, device: str) -> HairSolver:
    """The batched solver of a unit's worlds, at rest, its combs parked where they start."""
    rest = np.repeat(hair.positions.astype(np.float32)[None], plan.worlds, axis=0)
    solver = HairSolver(rest, config.sim, twist_gap=hair.twist_gap, device=device)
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
    return finish_unit(config, simulate_unit(config, unit, root, device=device, on_transitions=on_transitions),
                       device)


@dataclass
class SimulatedUnit:
    """A unit simulated, its states checked and voxelized into its open shard: `finish_unit` filters the
    candidates, writes the rest and commits it."""

    unit: WorkUnit
    strokes: list[SampledStroke]
    plan: UnitPlan
    rest: np.ndarray  # [S, N, 3] float32 m, head frame
    sim: "_Simulated"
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
    ends_at = np.bincount(plan.stroke_rows[plan.transitions[:, 0], plan.transitions[:, 2] + 1],
                          minlength=plan.num_states)  # candidate transitions completed by each state
    writer = ShardWriter(root, unit.name)
    with writer:  # removes the temporary shard if the simulation fails
        sim = _simulate(config, unit, plan, hair, writer, device, ends_at, on_transitions, timings,
                        record_in_thread)
    return SimulatedUnit(unit, strokes, plan, rest, sim, writer, timings)


def finish_unit(config: GenerateConfig, done: SimulatedUnit, device: str = "cpu") -> UnitResult:
    """The second part of `generate_unit`: filter, write and commit the shard."""
    unit, plan, writer, timings = done.unit, done.plan, done.writer, done.timings
    with writer:
        clock = time.perf_counter()
        stats = _write_unit(config, unit, plan, done.strokes, done.rest, done.sim, writer, device)
        writer.commit({
            "format": SHARD_FORMAT, "version": VERSION, "unit": unit.to_dict(), "seed": config.seed,
            "sim": json_ready(dataclasses.asdict(config.sim)), "code_version": code_version(), "device": device,
            "robot": robot_setup(), "stats": stats, "filter_names": list(FILTERS),
            "strokes": [json_ready({**s.params, "world": int(plan.stroke_world[j]), "motion": unit.first_motion + j,
                                    "rejections": list(s.rejections)}) for j, s in enumerate(done.strokes)],
        })
        timings["write"] = time.perf_counter() - clock
    return UnitResult(stats=stats, timings=timings)


@dataclass
class _Simulated:
    displacement: np.ndarray  # [M, S, N, 3] float16 m, state - rest
    valid: np.ndarray  # [M] bool
    stretch: np.ndarray  # [M]
    penetration: np.ndarray  # [M]
    force: np.ndarray  # [W, steps + 1] N
    diverged_step: np.ndarray  # [W], first step the solver reported the world diverged (large: never)


def _simulate(config, unit, plan, hair, writer, device, ends_at, on_transitions, timings,
              record_in_thread: bool) -> _Simulated:
    """Run the unit's worlds, record and voxelize the planned states (written into the shard as they come;
    `record_in_thread`: by a worker thread, in order, while the solver steps on)."""
    rest = hair.positions.astype(np.float32)
    head = default_head()
    W, M = plan.worlds, plan.num_states
    S, N = rest.shape[:2]
    X, Y, Z = config.grid.shape
    occupancy = writer.create("states/occupancy", (M, X, Y, Z), "bool", chunks=(1, X, Y, Z))
    orientation = writer.create("states/orientation", (M, X, Y, Z, 3), "float16", chunks=(1, X, Y, Z, 3))
    pinned = config.sim.pinned_vertices
    out = _Simulated(
        displacement=np.zeros((M, S, N, 3), np.float16), valid=np.ones(M, bool), stretch=np.zeros(M),
        penetration=np.zeros(M), force=np.zeros((W, plan.steps + 1)), diverged_step=np.full(W, np.iinfo(np.int64).max),
    )
    out.penetration[0] = checks.head_penetration(head, rest, pinned)
    voxelizer = _Voxelizer(config, unit, device, occupancy, orientation)
    voxelizer.add(0, rest)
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
        state = voxelize_points_torch(torch.from_numpy(xyz), torch.from_numpy(dirs), self.config.grid,
                                      valid=torch.from_numpy(valid), device=self.device)
        occ = state.occupancy.cpu().numpy()
        ori = state.orientation.to(torch.float16).cpu().numpy()
        for i, r in enumerate(self.rows):
            self.occupancy[r] = occ[i]
            self.orientation[r] = ori[i]
        self.rows, self.points = [], []
        self.seconds += time.perf_counter() - clock


def _write_unit(config, unit, plan, strokes, rest, sim: _Simulated, writer: ShardWriter, device: str) -> dict:
    """Transitions with their filter verdicts (their distances computed on `device`), the other arrays, and
    the stats."""
    f = config.filters
    S, N = rest.shape[:2]
    j, first, last = plan.transitions.T
    rows = plan.stroke_rows
    before, after = rows[j, first], rows[j, last + 1]
    world = plan.stroke_world[j]
    boundary_steps = plan.state_step[rows]  # [E, segments + 1]
    step_start, step_stop = boundary_steps[j, first], boundary_steps[j, last + 1]
    active_stop = np.minimum(step_stop, plan.stroke_start[j] + plan.stroke_active[j])
    max_force = np.array([sim.force[w, a + 1 : b + 1].max() for w, a, b in zip(world, step_start, step_stop)])
    key_tips, key_axes = zip(*(key_poses_from_track(plan.tool_tip[w], plan.tool_axis[w], a, b, config.key_poses)
                               for w, a, b in zip(world, step_start, active_stop)))
    # The comb's path so far in its stroke: hair it moved earlier in the stroke may still push its neighbours.
    stroke_start = plan.stroke_start[j]
    path_stop = np.maximum(active_stop, stroke_start)
    path_tips, path_axes = zip(*(key_poses_from_track(plan.tool_tip[w], plan.tool_axis[w], a, b, 2 * config.key_poses)
                                 for w, a, b in zip(world, stroke_start, path_stop)))
    moved, far_moved = _moved_strands(config, rest, sim, before, after, path_tips, path_axes,
                                      (path_stop - stroke_start) * config.sim.dt, device)
    failed = np.stack([
        ~sim.valid[before] | ~sim.valid[after] | (sim.diverged_step[world] <= step_stop),
        np.maximum(sim.stretch[before], sim.stretch[after]) > f.max_stretch,
        np.maximum(sim.penetration[before], sim.penetration[after]) > f.max_head_penetration_m,
        max_force < f.min_contact_force_n,
        max_force > f.max_force_n,
        moved < max(1, math.ceil(f.min_moved_fraction * S)),
        far_moved > f.max_far_moved_fraction * S,
    ])  # [len(FILTERS), T]
    reason = np.where(failed.any(axis=0), failed.argmax(axis=0) + 1, 0).astype(np.int8)

    i32 = lambda a: np.asarray(a, dtype=np.int32)  # noqa: E731
    f32 = lambda a: np.asarray(a, dtype=np.float32)  # noqa: E731
    writer.write("hair/rest", rest)
    writer.write("states/displacement", sim.displacement, chunks=(1, S, N, 3))
    for name, values in (("world", plan.state_world), ("stroke", plan.state_stroke),
                         ("boundary", plan.state_boundary), ("step", plan.state_step)):
        writer.write(f"states/{name}", i32(values))
    writer.write("states/valid", sim.valid)
    writer.write("states/stretch", f32(sim.stretch))
    writer.write("states/penetration_m", f32(sim.penetration))
    columns = {"before": before, "after": after, "world": world, "stroke": j, "first_segment": first,
               "last_segment": last, "step_start": step_start, "step_stop": step_stop, "active_stop": active_stop,
               "moved_strands": moved, "far_moved_strands": far_moved}
    for name, values in columns.items():
        writer.write(f"transitions/{name}", i32(values))
    writer.write("transitions/duration_s", f32((active_stop - step_start) * config.sim.dt))
    writer.write("transitions/key_tips", f32(np.stack(key_tips)))
    writer.write("transitions/key_axes", f32(np.stack(key_axes)))
    writer.write("transitions/max_force_n", f32(max_force))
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


def _moved_strands(config, rest, sim, before, after, path_tips, path_axes, duration_s, device: str = "cpu"
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per transition: strands that moved more than moved_m, and those of them that were at rest before it
    (within the gravity threshold of their rest shape) and stayed farther than far_m from the comb's path
    (path_tips/axes: its stroke so far; every vertex, before the motion)."""
    f = config.filters
    moved = np.zeros(len(before), np.int64)
    far = np.zeros(len(before), np.int64)
    as_f32: dict[int, np.ndarray] = {}  # a state's displacement in float32, converted once for all its transitions

    def displacement(row: int) -> np.ndarray:
        if row not in as_f32:
            as_f32[row] = sim.displacement[row].astype(np.float32)
        return as_f32[row]

    def largest_sq(v: np.ndarray) -> np.ndarray:  # [S, N, 3] -> [S], each strand's largest squared norm
        return np.einsum("snc,snc->sn", v, v).max(axis=-1)

    for t, (a, b) in enumerate(zip(before, after)):
        if not (sim.valid[a] and sim.valid[b]):
            continue
        mask = largest_sq(displacement(b) - displacement(a)) > f.moved_m**2
        moved[t] = int(mask.sum())
        started = mask & (largest_sq(displacement(a)) <= config.sim.gravity_threshold**2)
        if started.any():
            motion = Stroke(tips=path_tips[t], axes=path_axes[t], duration_s=max(float(duration_s[t]), 1e-3))
            xa = rest[started] + displacement(a)[started]
            d = distance_to_tool_path(xa.reshape(-1, 3), motion, num_poses=4 * config.key_poses,
                                      tool_length_m=config.sim.tool_length, device=device)
            far[t] = int((d.reshape(int(started.sum()), -1).min(axis=1) > f.far_m).sum())
    return moved, far


# ------------------------------------------------------------------------------------------------ driver
def generate_dataset(
    config: GenerateConfig,
    root: str | Path,
    *,
    shard: tuple[int, int] = (0, 1),
    device: str = "cpu",
    progress: bool = True,
    pipelined: bool | None = None,
) -> dict:
    """Generate (or resume) this worker's units of a dataset under root; returns the run summary.

    shard (i, n): this worker does the units k with k % n == i. Complete shards are skipped. The manifest
    is written first (or checked against the config of the dataset already there); the report at the end.
    pipelined: sample the next unit and write the last one in threads while a unit simulates (None: on CUDA
    devices; the CPU solver needs the cores itself: threads made 4 cpu-small units 7 % slower on 2 cores).
    The shards are the same either way.
    """
    from tqdm import tqdm

    config.validate()
    root = Path(root)
    i, n = shard
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"generate: expected shard (i, n) with 0 <= i < n, received {shard!r}")
    units = work_units(config)
    _write_or_check_manifest(root, config, units)
    mine = units[i::n]
    done = complete_shards(root)
    todo = [u for u in mine if u.name not in done]
    start = time.perf_counter()
    totals = {"units": 0, "candidates": 0, "transitions": 0}
    stages: dict[str, float] = {}
    bar = tqdm(total=sum(u.motions for u in todo) * config.spans_per_stroke, unit=" transitions", disable=not progress,
               desc=f"shard {i}/{n}", dynamic_ncols=True, smoothing=0.1)

    def account(result: UnitResult) -> None:
        totals["units"] += 1
        totals["candidates"] += result.stats["candidates"]
        totals["transitions"] += result.stats["transitions"]
        for name, seconds in result.timings.items():
            stages[name] = stages.get(name, 0.0) + seconds
        bar.set_postfix(units=f"{totals['units']}/{len(todo)}", kept=totals["transitions"])

    if pipelined is None:
        pipelined = device.startswith("cuda")
    with bar:
        if pipelined:
            _pipelined(config, todo, root, device, bar.update, account)
        else:
            for unit in todo:
                account(generate_unit(config, unit, root, device=device, on_transitions=bar.update))
    wall = time.perf_counter() - start
    info = dataset_info(root)
    summary = {
        "shard": f"{i}/{n}", "device": device, "units_total": len(units), "units_assigned": len(mine),
        "units_skipped": len(mine) - len(todo), "units_done": totals["units"], "candidates": totals["candidates"],
        "transitions": totals["transitions"], "wall_s": wall,
        "candidates_per_hour": 3600.0 * totals["candidates"] / wall if wall > 0 else 0.0,
        "transitions_per_hour": 3600.0 * totals["transitions"] / wall if wall > 0 else 0.0,
        "stage_s": stages,
    }
    write_json(root / REPORT, {**info, "last_run": summary})
    return {**summary, "dataset": info}


def _pipelined(config: GenerateConfig, todo: list[WorkUnit], root: Path, device: str,
               on_transitions: Callable[[int], None], account: Callable[[UnitResult], None]) -> None:
    """Generate units on a GPU with the host stages around the solver in threads: the next unit's strokes
    are sampled (robot checks), the unit's recorded states checked and voxelized, and the last unit
    filtered, written and committed while a unit simulates, when the host mostly waits on the GPU. On an
    H100 sampling and writing were 15 % of a unit's time, the states' checks and voxelization 29 %."""
    with ThreadPoolExecutor(1, "sample") as sampler, ThreadPoolExecutor(1, "write") as finisher:
        upcoming = sampler.submit(sample_unit, config, todo[0]) if todo else None
        finishing: Future | None = None
        for k, unit in enumerate(todo):
            sampled = upcoming
            upcoming = sampler.submit(sample_unit, config, todo[k + 1]) if k + 1 < len(todo) else None
            done = simulate_unit(config, unit, root, device=device, on_transitions=on_transitions, sampled=sampled,
                                 record_in_thread=True)
            if finishing is not None:
                account(finishing.result())
            finishing = finisher.submit(finish_unit, config, done, device)
        if finishing is not None:
            account(finishing.result())


def _write_or_check_manifest(root: Path, config: GenerateConfig, units: list[WorkUnit]) -> None:
    manifest = {"format": FORMAT, "version": VERSION, "config": config.to_dict(),
                "units": [u.name for u in units], "code_version": code_version()}
    if not (root / MANIFEST).exists():
        write_json(root / MANIFEST, manifest)
        return
    old = read_manifest(root)
    if old["config"] != manifest["config"]:
        diff = sorted(k for k in set(old["config"]) | set(manifest["config"])
                      if old["config"].get(k) != manifest["config"].get(k))
        raise ConfigError(f"{root}: holds a dataset generated with another configuration (differs in {diff}); "
                          "resume with the same arguments or choose another --out")
    if old.get("code_version") != manifest["code_version"]:
        warnings.warn(f"{root}: resuming with code {manifest['code_version']} on a dataset started with "
                      f"{old.get('code_version')}", stacklevel=3)


# ---------------------------------------------------------------------------------------------- helpers
def json_ready(value):
    """Nested tuples -> lists, numpy scalars and arrays -> Python values (for JSON and zarr attributes)."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _merge(base: dict, overrides: Mapping) -> dict:
    out = dict(base)
    for k, v in overrides.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def _build(kind, values: Mapping, where: str):
    names = {f.name: f for f in dataclasses.fields(kind)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown fields {unknown}; valid: {sorted(names)}")
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return kind(**converted)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def print_summary(summary: dict, stream=sys.stdout) -> None:
    """The end-of-run summary, human-readable."""
    d = summary["dataset"]
    print(f"shard {summary['shard']} on {summary['device']}: {summary['units_done']} units generated, "
          f"{summary['units_skipped']} already complete (of {summary['units_assigned']} assigned, "
          f"{summary['units_total']} in the dataset)", file=stream)
    print(f"  {summary['transitions']} transitions kept of {summary['candidates']} candidates in "
          f"{summary['wall_s']:.1f} s: {summary['transitions_per_hour']:.0f} kept/h, "
          f"{summary['candidates_per_hour']:.0f} candidates/h", file=stream)
    if summary["stage_s"]:
        print("  time: " + ", ".join(f"{k} {v:.1f} s" for k, v in summary["stage_s"].items()), file=stream)
    t = d["totals"]
    print(f"  dataset: {d['units']['complete']}/{d['units']['expected']} units, {t['transitions']} transitions, "
          f"{t['valid_states']} states; filtered {t['filtered']}; rejected strokes {t['rejected_strokes']}",
          file=stream)
