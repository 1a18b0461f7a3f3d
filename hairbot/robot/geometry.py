"""The arm's geometry in the head frame: points sampled on its collision shapes, distances to the head, and
segment-segment distances for self-collision. The safety rules (`hairbot.robot.safety`) and planning use it.

Every collision shape of the arm, the tool and the camera (capsules and cylinders along their axis, boxes and
spheres by their bounding sphere) is sampled at points at most a spacing apart, each point carrying the
shape's radius plus half the actual spacing. Distances are 1-Lipschitz, so a clearance that holds at the points
holds for the whole shape. Distances to the head use `hairbot.head`'s signed distance grid (exact to the mesh).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hairbot.head import HeadModel
from hairbot.robot import uf850_constants as uf850
from hairbot.robot.model import RobotModel

TOOL_SHAPES = ("comb_shaft", "comb_adapter", "d405_housing")
"""Collision shapes that belong to the tool (for the speed rules and the shaft rule)."""


def sqdist(points: np.ndarray, c: np.ndarray) -> np.ndarray:
    """|points - c|^2 over the last axis (3), without a reduction over a length-3 axis (slow in numpy)."""
    x, y, z = points[..., 0] - c[0], points[..., 1] - c[1], points[..., 2] - c[2]
    return x * x + y * y + z * z


_HEAD_BOUNDS: dict[int, tuple] = {}


def _head_bounds(head: HeadModel) -> tuple:
    """(mesh AABB lo, hi, bounding-sphere centre, radius, grid lo, grid hi) of a head, computed once."""
    key = id(head)
    if key not in _HEAD_BOUNDS:
        b_lo, b_hi = head.bounds
        grid_hi = head.origin + (np.array(head.sdf_grid.shape) - 1) * head.voxel
        _HEAD_BOUNDS[key] = (
            b_lo,
            b_hi,
            0.5 * (b_lo + b_hi),
            0.5 * float(np.linalg.norm(b_hi - b_lo)),
            head.origin,
            grid_hi,
        )
    return _HEAD_BOUNDS[key]


def head_distance(head: HeadModel, points: np.ndarray, far_m: float = 0.1) -> np.ndarray:
    """Signed distance to the head surface, m (negative inside). Points within `far_m` of the head's bounding
    sphere get the grid's trilinear value (the grid reaches 5 cm beyond the head; beyond it, the distance to
    the head's bounding box); farther points get their distance to the bounding sphere, a lower bound that
    exceeds `far_m`. points [..., 3] -> [...]."""
    p = np.asarray(points, dtype=np.float64)
    b_lo, b_hi, center, radius, g_lo, g_hi = _head_bounds(head)
    flat = p.reshape(-1, 3)
    out = np.sqrt(sqdist(flat, center)) - radius
    near = np.flatnonzero(out < far_m)
    if len(near):
        q = flat[near]
        inside = ((q >= g_lo) & (q <= g_hi)).all(axis=1)
        d = np.sqrt((np.maximum(np.maximum(b_lo - q, q - b_hi), 0.0) ** 2).sum(axis=1))
        if inside.any():
            d[inside] = head.sdf(q[inside])
        out[near] = d
    return out.reshape(p.shape[:-1])


@dataclass
class ArmGeometry:
    """Points sampled on the robot's collision shapes, per sample, in the head frame."""

    points: np.ndarray  # [T, P, 3] m
    radius: np.ndarray  # [P] m
    link: np.ndarray  # [P] int 0..6
    shape: np.ndarray  # [P] int, index into names
    names: tuple[str, ...]
    tip: np.ndarray  # [T, 3] m, tool tip
    axis: np.ndarray  # [T, 3] unit, tip -> flange
    dist_from_tip: np.ndarray  # [P] m along the tool for comb_shaft points, else nan


@functools.cache
def _shape_points(robot: RobotModel, spacing: tuple[float, float], tool_only: bool) -> tuple:
    """Per link: the sampled points of its collision shapes in the link frame, with their (inflated) radius,
    shape index and distance from the tool tip along the comb (nan elsewhere); computed once per robot.
    spacing: (arm, tool) maximum point spacing; each point's radius grows by half the actual spacing."""
    tip_local = robot.T_flange_tip[:3, 3]
    per_link: dict[int, list] = {}
    for s_index, s in enumerate(robot.collision_shapes):
        is_tool = s.name in TOOL_SHAPES
        if tool_only and not is_tool:
            continue
        length = float(np.linalg.norm(s.p1 - s.p0))
        n = 1 if length < 1e-9 else max(2, math.ceil(length / spacing[1 if is_tool else 0]) + 1)
        local = s.p0[None] + np.linspace(0.0, 1.0, n)[:, None] * (s.p1 - s.p0)[None]
        radius = s.radius + (0.5 * length / (n - 1) if n > 1 else 0.0)
        dist = np.linalg.norm(local - tip_local, axis=1) if s.name == "comb_shaft" else np.full(n, np.nan)
        per_link.setdefault(s.link, []).append((local, np.full(n, radius), np.full(n, s_index), dist))
    groups = []
    for link in sorted(per_link):
        parts = per_link[link]
        groups.append((link, *(np.concatenate([p[i] for p in parts]) for i in range(4))))
    return tuple(groups)


def arm_geometry(
    robot: RobotModel, q: np.ndarray, spacing: tuple[float, float] = (0.02, 0.01), tool_only: bool = False
) -> ArmGeometry:
    """Batched forward kinematics (DH) of the robot's collision shapes and tool tip, head frame.
    q [T, 6] -> ArmGeometry (points with radii inflated by half their spacing: see `_shape_points`).
    tool_only: only the shapes in TOOL_SHAPES (cheaper; for speed checks)."""
    q = np.asarray(q, dtype=np.float64)
    T_hb = robot.T_head_base
    if tool_only:
        frames = {6: T_hb @ uf850.dh_flange_pose(q)}
    else:
        poses = T_hb @ uf850.dh_link_poses(q)
        frames = {0: np.broadcast_to(T_hb, (len(q), 4, 4))} | {i + 1: poses[:, i] for i in range(uf850.NUM_JOINTS)}
    groups = _shape_points(robot, (float(spacing[0]), float(spacing[1])), tool_only)
    chunks = []
    for link, local, _, _, _ in groups:
        T = frames[link]
        chunks.append(local @ T[:, :3, :3].transpose(0, 2, 1) + T[:, None, :3, 3])  # [T, n, 3]
    T_tip = frames[6] @ robot.T_flange_tip
    return ArmGeometry(
        points=np.concatenate(chunks, axis=1),
        radius=np.concatenate([g[2] for g in groups]),
        link=np.concatenate([np.full(len(g[1]), g[0]) for g in groups]),
        shape=np.concatenate([g[3] for g in groups]),
        names=tuple(s.name for s in robot.collision_shapes),
        tip=T_tip[:, :3, 3],
        axis=-T_tip[:, :3, 2],
        dist_from_tip=np.concatenate([g[4] for g in groups]),
    )


SELF_PAIRS = (((4,), (0, 1)), ((5, 6), (0, 1, 2, 3)))
"""Link groups checked against each other for self-collision: the forearm against the base and shoulder; the
wrist, flange, tool and camera against the base, shoulder, upper arm and elbow. (Neighbouring links overlap
at their joints by construction and are not compared.)"""


@functools.cache
def self_pairs(robot: RobotModel) -> tuple:
    """(links [S], p0 [S, 3], p1 [S, 3], pair index arrays i [K], j [K], radii [K], half lengths [K])."""
    shapes = robot.collision_shapes
    pairs = [
        (i, j)
        for a, b in SELF_PAIRS
        for i, si in enumerate(shapes)
        if si.link in a
        for j, sj in enumerate(shapes)
        if sj.link in b
    ]
    i = np.array([p[0] for p in pairs], dtype=np.int64)
    j = np.array([p[1] for p in pairs], dtype=np.int64)
    radius = np.array([s.radius for s in shapes])
    length = np.array([np.linalg.norm(s.p1 - s.p0) for s in shapes])
    return (
        np.array([s.link for s in shapes]),
        np.stack([s.p0 for s in shapes]),
        np.stack([s.p1 for s in shapes]),
        i,
        j,
        radius[i] + radius[j],
        0.5 * (length[i] + length[j]),
    )


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Distance between segments p0-p1 and q0-q1 (Ericson, Real-Time Collision Detection 5.1.9), vectorised.
    [..., 3] each -> [...]."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    eps = 1e-12
    denom = a * e - b * b
    safe_a = np.maximum(a, eps)
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.maximum(denom, eps), 0.0, 1.0), 0.0)
    s = np.where(e <= eps, np.clip(-c / safe_a, 0.0, 1.0), s)  # q is a point
    s = np.where(a <= eps, 0.0, s)  # p is a point
    t = np.where(e > eps, (b * s + f) / np.maximum(e, eps), 0.0)
    # Clamp t to [0, 1] and recompute s for the clamped t.
    s = np.where(t < 0.0, np.where(a > eps, np.clip(-c / safe_a, 0.0, 1.0), 0.0), s)
    s = np.where(t > 1.0, np.where(a > eps, np.clip((b - c) / safe_a, 0.0, 1.0), 0.0), s)
    t = np.clip(t, 0.0, 1.0)
    closest = (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)
    return np.sqrt((closest * closest).sum(-1))
