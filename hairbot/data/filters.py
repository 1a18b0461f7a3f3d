"""The filters of the candidate transitions (paper, appendix "Data Processing": low-quality samples removed).

`FILTERS`, in order; a candidate is removed by the first that applies and counted under its name
(thresholds: `FilterConfig`):
    diverged           the simulation produced non-finite or runaway positions in either state or in between
    excessive_stretch  a segment of either state is longer or shorter than at rest by > max_stretch
    head_penetration   a free vertex of either state lies deeper than max_head_penetration_m inside the head
    no_contact         the hair's force on the comb stayed below min_contact_force_n for the whole sub-motion
    excessive_force    the hair's force on the comb exceeded max_force_n (the safety layer's hair-force limit)
    small_change       fewer than max(1, ceil(min_moved_fraction * S)) strands moved more than moved_m
    nonlocal_change    more than max_far_moved_fraction * S strands that were still at rest (never disturbed:
                       within the gravity threshold of where they were before the unit's first stroke, state
                       row 0: the rest shape, or with gravity "always" the settled hair) started moving
                       although every vertex of theirs was farther than far_m from the comb's path in the
                       stroke so far (from its start to the end of the sub-motion): a cascade through the
                       gravity scheduling and inter-strand contacts rather than combing (the paper's dynamics
                       is about the near-motion region). Strands the comb moved in an earlier sub-motion and
                       that are still settling, or that their settling neighbours push, are not a cascade and
                       do not count.
Removed candidates stay in the shard, marked (`transitions/reason`); loaders serve the kept ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hairbot.data.config import GenerateConfig
from hairbot.data.units import UnitPlan
from hairbot.state.motion import distance_to_tool_path
from hairbot.stroke import Stroke, ToolTrack

if TYPE_CHECKING:
    from hairbot.data.simulate import RecordedStates

FILTERS = (
    "diverged",
    "excessive_stretch",
    "head_penetration",
    "no_contact",
    "excessive_force",
    "small_change",
    "nonlocal_change",
)
"""Named filter criteria, in the order they are applied (`transitions/reason` r > 0 is FILTERS[r - 1])."""


@dataclass
class Candidates:
    """A unit's candidate transitions (T of them) with what the filters judged them on and their verdicts."""

    columns: dict[str, np.ndarray]
    """[T] int each: before, after (state rows), world, stroke, first_segment, last_segment, step_start,
    step_stop, active_stop (steps), moved_strands, far_moved_strands."""
    duration_s: np.ndarray
    """[T] s: the comb's active time in the sub-motion."""
    key_tips: np.ndarray
    """[T, K, 3] m: K tool tips uniform in time over the sub-motion's active steps (head frame)."""
    key_axes: np.ndarray
    """[T, K, 3] unit: the tool axes at the same times."""
    max_force_n: np.ndarray
    """[T] N: the largest hair force on the comb over the sub-motion."""
    reason: np.ndarray
    """[T] int8: 0 kept; r > 0 removed by FILTERS[r - 1]."""


def judge_candidates(
    config: GenerateConfig, plan: UnitPlan, rest: np.ndarray, sim: "RecordedStates", device: str = "cpu"
) -> Candidates:
    """Every candidate transition of a simulated unit and the first filter that removes it (distances to the
    comb's path computed on `device`). rest [S, N, 3] m, head frame."""
    f = config.filters
    S = rest.shape[0]
    j, first, last = plan.transitions.T
    rows = plan.stroke_rows
    before, after = rows[j, first], rows[j, last + 1]
    world = plan.stroke_world[j]
    boundary_steps = plan.state_step[rows]  # [E, segments + 1]
    step_start, step_stop = boundary_steps[j, first], boundary_steps[j, last + 1]
    active_stop = np.minimum(step_stop, plan.stroke_start[j] + plan.stroke_active[j])
    max_force = np.array([sim.force[w, a + 1 : b + 1].max() for w, a, b in zip(world, step_start, step_stop)])
    tracks = [ToolTrack.per_step(plan.tool_tip[w], plan.tool_axis[w]) for w in range(plan.worlds)]
    key_tips, key_axes = zip(
        *(tracks[w].window(a, b).key_poses(config.key_poses) for w, a, b in zip(world, step_start, active_stop))
    )
    # The comb's path so far in its stroke: hair it moved earlier in the stroke may still push its neighbours.
    stroke_start = plan.stroke_start[j]
    path_stop = np.maximum(active_stop, stroke_start)
    path_tips, path_axes = zip(
        *(tracks[w].window(a, b).key_poses(2 * config.key_poses) for w, a, b in zip(world, stroke_start, path_stop))
    )
    moved, far_moved = moved_strands(
        config, rest, sim, before, after, path_tips, path_axes, (path_stop - stroke_start) * config.sim.dt, device
    )
    failed = np.stack(
        [
            ~sim.valid[before] | ~sim.valid[after] | (sim.diverged_step[world] <= step_stop),
            np.maximum(sim.stretch[before], sim.stretch[after]) > f.max_stretch,
            np.maximum(sim.penetration[before], sim.penetration[after]) > f.max_head_penetration_m,
            max_force < f.min_contact_force_n,
            max_force > f.max_force_n,
            moved < max(1, math.ceil(f.min_moved_fraction * S)),
            far_moved > f.max_far_moved_fraction * S,
        ]
    )  # [len(FILTERS), T]
    reason = np.where(failed.any(axis=0), failed.argmax(axis=0) + 1, 0).astype(np.int8)
    columns = {
        "before": before,
        "after": after,
        "world": world,
        "stroke": j,
        "first_segment": first,
        "last_segment": last,
        "step_start": step_start,
        "step_stop": step_stop,
        "active_stop": active_stop,
        "moved_strands": moved,
        "far_moved_strands": far_moved,
    }
    return Candidates(
        columns=columns,
        duration_s=(active_stop - step_start) * config.sim.dt,
        key_tips=np.stack(key_tips),
        key_axes=np.stack(key_axes),
        max_force_n=max_force,
        reason=reason,
    )


def moved_strands(
    config: GenerateConfig,
    rest: np.ndarray,
    sim: "RecordedStates",
    before,
    after,
    path_tips,
    path_axes,
    duration_s,
    device: str = "cpu",
) -> tuple[np.ndarray, np.ndarray]:
    """Per transition: strands that moved more than moved_m, and those of them that were at rest before it
    (within the gravity threshold of where they were at the unit's start, state row 0) and stayed farther than
    far_m from the comb's path (path_tips/axes [P, 3]: its stroke so far; every vertex, before the motion).
    before, after: state rows; duration_s: the path's duration, s. -> ([T] int, [T] int)."""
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
        started = mask & (largest_sq(displacement(a) - displacement(0)) <= config.sim.gravity_threshold**2)
        if started.any():
            motion = Stroke(tips=path_tips[t], axes=path_axes[t], duration_s=max(float(duration_s[t]), 1e-3))
            xa = rest[started] + displacement(a)[started]
            d = distance_to_tool_path(
                xa.reshape(-1, 3),
                motion,
                num_poses=4 * config.key_poses,
                tool_length_m=config.sim.tool_length,
                device=device,
            )
            far[t] = int((d.reshape(int(started.sum()), -1).min(axis=1) > f.far_m).sum())
    return moved, far
