"""Warp kernels of the XPBD strand solver. They run unchanged on "cpu" and "cuda:N".

Layout: every array is flat over particles p = g * N + i, where g = w * S + s is the global strand index
(world w, strand s) and i the vertex along the strand (i = 0 is the root). Rest data is per particle so the
worlds of a batch may hold different hairstyles with the same (S, N).

Internal constraints (stretch, bending, twist) and head/comb contacts run as coloured Gauss-Seidel phases,
deterministic without atomics. One thread block per strand runs every phase of a substep in one launch, with
block barriers between phases, on the strand's state held in shared memory (`solve_strands`). After the
iterations a per-strand follow-the-leader sweep makes strands exactly inextensible and settles contact
priorities. Inter-strand contacts (`hairbot.sim.contacts`) run once per substep, Jacobi-style, on particles
sorted by cell. Strands that came to rest sleep (skip the solve) until something can touch them
(`prepare_solve`): while the comb works one region, most of the hair rests.

Modules (each its own Warp module; their functions are shared across them):

- `geometry`: pose and axis interpolation, closest points, the head's distance grid.
- `constraints`: distance and angle projections and their coloured phases.
- `colliders`: the head and comb colliders and the per-particle contact record.
- `step`: the kernels around the strand solve (prediction, poses, wake-up, gravity, divergence) and the
  velocity update.
- `strand_solve`: the per-strand solve kernel and its split sweep.

Every name is re-exported here: `kernels.integrate`, `from hairbot.sim.kernels import EPS`.
"""

from hairbot.sim.kernels.colliders import (
    CONTACT_HEAD,
    CONTACT_TOOL,
    SLACK_ROUNDING,
    ContactRecord,
    HeadCollider,
    ToolCollider,
    collide_head,
    collide_tool_particle,
    collide_tool_segment,
    comb_margin,
    head_contact,
    head_slack,
    head_velocity,
    record_contact,
    segment_clear_of_comb,
    tool_contact,
    tool_slack,
    tool_velocity,
)
from hairbot.sim.kernels.constraints import angle_phase, at_length, project_angle, project_distance, stretch_phase
from hairbot.sim.kernels.geometry import (
    EPS,
    closest_on_segment,
    is_finite3,
    lerp_axis,
    pose_lerp,
    rotate_between,
    sdf_sample,
    segment_segment_params,
)
from hairbot.sim.kernels.step import (
    SubstepPoses,
    find_divergence,
    integrate,
    interpolate_poses,
    prepare_solve,
    schedule_gravity,
    update_velocity,
    world_to_solver,
)
from hairbot.sim.kernels.strand_solve import (
    HEAD_ROUNDS,
    SHARED_FLOAT_VIEW,
    SHARED_INT_VIEW,
    SHARED_VEC3_VIEW,
    STRAND_SHARED_FLOATS,
    StrandSolveParams,
    finish_strands,
    follow_the_leader,
    solve_strands,
    strand_barrier,
    strand_rest_speed,
    sweep_strands,
)

__all__ = [
    "CONTACT_HEAD",
    "CONTACT_TOOL",
    "EPS",
    "HEAD_ROUNDS",
    "SHARED_FLOAT_VIEW",
    "SHARED_INT_VIEW",
    "SHARED_VEC3_VIEW",
    "SLACK_ROUNDING",
    "STRAND_SHARED_FLOATS",
    "ContactRecord",
    "HeadCollider",
    "StrandSolveParams",
    "SubstepPoses",
    "ToolCollider",
    "angle_phase",
    "at_length",
    "closest_on_segment",
    "collide_head",
    "collide_tool_particle",
    "collide_tool_segment",
    "comb_margin",
    "find_divergence",
    "finish_strands",
    "follow_the_leader",
    "head_contact",
    "head_slack",
    "head_velocity",
    "integrate",
    "interpolate_poses",
    "is_finite3",
    "lerp_axis",
    "pose_lerp",
    "prepare_solve",
    "project_angle",
    "project_distance",
    "record_contact",
    "rotate_between",
    "schedule_gravity",
    "sdf_sample",
    "segment_clear_of_comb",
    "segment_segment_params",
    "solve_strands",
    "strand_barrier",
    "strand_rest_speed",
    "stretch_phase",
    "sweep_strands",
    "tool_contact",
    "tool_slack",
    "tool_velocity",
    "update_velocity",
    "world_to_solver",
]
