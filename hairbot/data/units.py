"""Work units and their layout in time.

A work unit is (style, unit index): `GenerateConfig.worlds` hair worlds x `strokes_per_world` strokes of one
style, simulated together by one batched `HairSolver`. Its strokes come from a generator seeded by
(seed, crc32(style), unit index), so a unit's content depends on nothing else: not on the other styles, the
shard assignment, or what ran before it in the process.

In a unit each world combs its strokes one after another (the hair is not reset between them, so later
strokes start from messed states). A stroke's per-step tool track (`hairbot.data.strokes`) is split in time
into `segments` equal sub-motions; the last one also holds `settle_s` of rest after the comb has left. The
states at the segment boundaries are recorded, and every run of 1..`max_span` consecutive segments is a
candidate transition (state before, sub-motion, state after): 4 segments, span 4 -> 10 candidates per stroke.
`plan_unit` lays this out; times are solver steps of `SimConfig.dt` s.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

from hairbot.data.config import GenerateConfig
from hairbot.data.strokes import SampledStroke
from hairbot.errors import ConfigError
from hairbot.hair.styles import style_split


@dataclass(frozen=True)
class WorkUnit:
    """One shard: strokes first_motion .. first_motion + motions - 1 of one style."""

    style: str
    index: int
    first_motion: int
    motions: int

    @property
    def name(self) -> str:
        """The shard's name, <style>-<index:04d>."""
        return f"{self.style}-{self.index:04d}"

    @property
    def split(self) -> str:
        return style_split(self.style)

    def rng(self, seed: int, stream: int, *more: int) -> np.random.Generator:
        """Generator of one random stream of this unit (0: strokes, 1: point down-sampling of state `more`)."""
        return np.random.default_rng([seed, zlib.crc32(self.style.encode()), self.index, stream, *more])

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "style": self.style,
            "split": self.split,
            "index": self.index,
            "first_motion": self.first_motion,
            "motions": self.motions,
        }


def work_units(config: GenerateConfig) -> list[WorkUnit]:
    """All units of a dataset, styles in config order, motions_per_unit strokes each (the last one fewer)."""
    per = config.motions_per_unit
    return [
        WorkUnit(style=s, index=k, first_motion=k * per, motions=min(per, config.motions - k * per))
        for s in config.styles
        for k in range(math.ceil(config.motions / per))
    ]


@dataclass
class UnitPlan:
    """When and where every stroke runs in a unit, which states are recorded, which transitions they form.

    Steps are the solver's: state at step s = after s steps. Row 0 is the start state shared by all worlds
    (the rest shape, or with gravity "always" the hair settled under gravity: `hairbot.data.simulate`).
    E strokes, M states, W worlds, T candidate transitions.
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
    tool_tip: np.ndarray  # [W, steps + 1, 3] m, head frame, the pose at step k
    tool_axis: np.ndarray  # [W, steps + 1, 3] unit, tip -> flange
    tool_active: np.ndarray  # [W, steps + 1] bool, the comb is in the scene during step k-1 -> k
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
        raise ConfigError(
            f"GenerateConfig.segments: a stroke of {int(active.min())} steps cannot be split into "
            f"{config.segments} sub-motions; lower segments or slow the strokes"
        )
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
    records = sorted(
        (int(boundaries[j, b]), int(stroke_world[j]), j, b)
        for j in range(len(strokes))
        for b in range(1, config.segments + 1)
    )
    rows = np.zeros((len(strokes), config.segments + 1), dtype=np.int64)
    for r, (_, _, j, b) in enumerate(records, start=1):
        rows[j, b] = r
    for w in range(worlds):
        mine = np.flatnonzero(stroke_world == w)
        for prev, j in zip(mine[:-1], mine[1:]):
            rows[j, 0] = rows[prev, -1]
    transitions = np.array(
        [
            (j, a, b - 1)
            for j in range(len(strokes))
            for a in range(config.segments)
            for b in range(a + 1, min(config.segments, a + config.max_span) + 1)
        ],
        dtype=np.int64,
    )
    return UnitPlan(
        worlds=worlds,
        steps=steps,
        stroke_world=stroke_world,
        stroke_start=starts,
        stroke_active=active,
        stroke_rows=rows,
        state_world=np.array([-1] + [r[1] for r in records]),
        state_stroke=np.array([-1] + [r[2] for r in records]),
        state_boundary=np.array([0] + [r[3] for r in records]),
        state_step=np.array([0] + [r[0] for r in records]),
        tool_tip=tip,
        tool_axis=axis / np.linalg.norm(axis, axis=-1, keepdims=True),
        tool_active=on,
        transitions=transitions,
    )
