"""The Warp structs the solver's kernels read, built once from the config, the head and the rest shape: the
strand solve's constants, the head and comb colliders, the per-particle contact record and the substep poses.
Positions in m (solver frame), times in s."""

from __future__ import annotations

import numpy as np
import warp as wp

from hairbot.head import HeadModel
from hairbot.sim import kernels
from hairbot.sim.config import SimConfig
from hairbot.sim.rest_data import distance_grid_bounds, root_hair

NO_HEAD_CLEARANCE_M = 1.0e3
"""Distance of every point from the head where `SimConfig.head_contacts` is off: a grid of this constant never
reports a contact."""


def strand_solve_params(cfg: SimConfig) -> kernels.StrandSolveParams:
    """The per-strand constraint solve's constants (the config does not change)."""
    h = cfg.substep_dt
    params = kernels.StrandSolveParams()
    params.stretch_iterations = cfg.stretch_iterations
    params.bending_iterations = cfg.bending_iterations
    params.twist_iterations = cfg.twist_iterations
    params.alpha_stretch = cfg.stretch_compliance / h**2
    params.alpha_bend = cfg.bending_compliance / h**2
    params.alpha_twist = cfg.twist_compliance / h**2
    params.relax = cfg.relaxation
    params.radius = cfg.particle_radius
    params.dt = h
    params.inextensible = int(cfg.stretch_compliance == 0.0)
    params.ftl_correction = cfg.ftl_velocity_correction if params.inextensible else 0.0
    params.slip_stretch = cfg.tool_slip_stretch
    params.mass_scale = cfg.force_linear_density / cfg.linear_density
    params.rest_speed = cfg.rest_speed
    params.max_speed = cfg.max_speed
    params.sleep_at_rest = int(cfg.sleep_at_rest)
    return params


def head_collider(head: HeadModel, rest: np.ndarray, cfg: SimConfig, device) -> kernels.HeadCollider:
    """The head's distance grid and per-particle contact margins for rest positions [W, S, N, 3].

    A particle's contact distance to the head is the particle radius, but never more than its clearance in the
    rest shape: vertices near the roots sit closer to the scalp than a radius, and pushing them out at the first
    step would stretch the short root segments many times over. Hair may not get closer to the head than it
    started, or than the radius. With `head_contacts` off the grid is a constant far distance."""
    P = rest.size // 3
    collider = kernels.HeadCollider()
    grid = head.sdf_grid if cfg.head_contacts else np.full_like(head.sdf_grid, NO_HEAD_CLEARANCE_M)
    collider.sdf = wp.array(grid, dtype=float, device=device)
    collider.origin = wp.vec3(*head.origin)
    collider.inv_voxel = 1.0 / head.voxel
    clearance = head.sdf(rest.reshape(-1, 3))
    margin = np.clip(clearance, 0.0, cfg.particle_radius).astype(np.float32)
    collider.margin = wp.array(np.ascontiguousarray(margin).reshape(-1), dtype=float, device=device)
    collider.slack = wp.zeros(P, dtype=float, device=device)
    collider.lipschitz, collider.boundary_clearance = distance_grid_bounds(grid, head.voxel)
    collider.friction = cfg.head_friction
    return collider


def tool_collider(rest: np.ndarray, cfg: SimConfig, device) -> tuple[kernels.ToolCollider, np.ndarray]:
    """The comb's capsule and which particles it touches; -> (collider, passes_over [W, S, N] bool: the root
    hair the comb passes over, `rest_data.root_hair`)."""
    P = rest.size // 3
    collider = kernels.ToolCollider()
    collider.radius = cfg.tool_radius
    collider.length = cfg.tool_length
    collider.friction = cfg.tool_friction
    collider.slack = wp.zeros(P, dtype=float, device=device)
    passes_over = root_hair(rest, cfg)
    touches = np.ascontiguousarray((~passes_over).reshape(-1).astype(np.int32))
    collider.touches = wp.array(touches, dtype=int, device=device)
    return collider, passes_over


def contact_record(particles: int, device) -> kernels.ContactRecord:
    """Each particle's last head or comb contact, zeroed."""
    record = kernels.ContactRecord()
    record.normal = wp.zeros(particles, dtype=wp.vec3, device=device)
    record.depth = wp.zeros(particles, dtype=float, device=device)
    record.velocity = wp.zeros(particles, dtype=wp.vec3, device=device)
    record.friction = wp.zeros(particles, dtype=float, device=device)
    record.kind = wp.zeros(particles, dtype=int, device=device)
    return record


def substep_poses(worlds: int, device) -> kernels.SubstepPoses:
    """Each world's head pose and comb pose at a substep's start and end, zeroed."""
    poses = kernels.SubstepPoses()
    poses.head = wp.zeros(worlds, dtype=wp.transform, device=device)
    poses.head_prev = wp.zeros(worlds, dtype=wp.transform, device=device)
    for name in ("tip0", "axis0", "tip1", "axis1"):
        setattr(poses, name, wp.zeros(worlds, dtype=wp.vec3, device=device))
    return poses
