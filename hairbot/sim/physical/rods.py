"""`CosseratRods`: the Warp arrays of the `physical` preset's strands (material frames, rest Darboux vectors,
stiffnesses from each strand's `Material`) and the launch sequence of one `HairSolver` step with them.

The arrays are [strands, N] over every world's strands (g = w * S + s), positions relative to each strand's
rest root (see `hairbot.sim.kernels.direct_solve`). Positions in m, velocities in m/s, frames as unit
quaternions (xyzw).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from hairbot.sim import contacts
from hairbot.sim.config import SimConfig
from hairbot.sim.kernels import direct_solve as ds
from hairbot.sim.launch import launch_inter_strand_contacts, launch_prepare, launch_step_end, launch_substep_poses
from hairbot.sim.material import Material, RodProperties, joint_lengths, rod_properties, strand_materials
from hairbot.sim.physical.frames import darboux, qmul, rest_frames

if TYPE_CHECKING:
    from hairbot.sim.solver import HairSolver

__all__ = ["CosseratRods", "launch_rod_step"]


class CosseratRods:
    """Rod state and constants of B worlds of S strands of N vertices.

    rest: [W, S, N, 3] m, solver frame (= head frame at the start). materials: one `Material` for all, one
    per strand or one per strand of every world (None: `WISP`). pinned: root vertices that follow the head
    (2: the first segment's frame too)."""

    def __init__(
        self,
        rest: np.ndarray,
        materials: Material | Sequence[Material] | None,
        config: SimConfig,
        pinned: int,
        device,
    ):
        W, S, N = rest.shape[:3]
        G = W * S
        self.num_strands, self.num_vertices = G, N
        self.materials = strand_materials(materials, W, S)
        x = np.asarray(rest, np.float64).reshape(G, N, 3)
        seg = np.linalg.norm(np.diff(x, axis=1), axis=-1)  # [G, N-1]
        lbar = joint_lengths(seg, pinned - 1)  # [G, N-2]
        self.properties: RodProperties = rod_properties(self.materials, seg, lbar)
        props = self.properties
        inv_mass = props.inv_mass.copy()
        inv_mass[:, :pinned] = 0.0
        inv_inertia = props.inv_inertia.copy()
        inv_inertia[:, : pinned - 1] = 0.0  # a segment between pinned vertices is pinned
        q = np.zeros((G, N, 4))
        q[..., 3] = 1.0
        q[:, : N - 1] = rest_frames(x)
        omega0 = np.zeros((G, N, 3))
        omega0[:, : N - 2] = darboux(q[:, : N - 1], lbar)
        joint = np.zeros((G, N))
        joint[:, : N - 2] = lbar
        rest_length = np.zeros((G, N))
        rest_length[:, :-1] = seg
        anchor = x[:, 0]
        self.anchor64 = anchor
        self.inv_mass64 = inv_mass

        def arr(a, dtype, shape=None):
            a = np.ascontiguousarray(a, np.float32)
            return wp.array(a if shape is None else a.reshape(shape), dtype=dtype, device=device)

        rods = ds.RodArrays()
        rods.x = arr(x - anchor[:, None], wp.vec3)
        rods.x_start = arr(x - anchor[:, None], wp.vec3)
        rods.rest_rel = arr(x - anchor[:, None], wp.vec3)
        rods.anchor = arr(anchor, wp.vec3)
        rods.inv_mass = arr(inv_mass, float)
        rods.rest_length = arr(rest_length, float)
        rods.joint_length = arr(joint, float)
        rods.q = arr(q, wp.quat)
        rods.q_start = arr(q, wp.quat)
        rods.q_rest = arr(q, wp.quat)
        rods.omega = wp.zeros((G, N), dtype=wp.vec3, device=device)
        rods.inv_inertia = arr(inv_inertia, wp.vec3)
        rods.darboux = arr(omega0, wp.vec3)
        rods.stretch_compliance = arr(props.stretch_compliance, wp.vec3)
        rods.bend_compliance = arr(props.bend_compliance, wp.vec3)
        rods.damping = arr(props.damping, wp.vec2)
        for name in ("lam_s", "lam_b", "c0_s", "c0_b"):
            setattr(rods, name, wp.zeros((G, N), dtype=wp.vec3, device=device))
        rods.d_inv = wp.zeros((G, N), dtype=ds.mat66, device=device)
        rods.upper = wp.zeros((G, N), dtype=ds.mat66, device=device)
        rods.y = wp.zeros((G, N), dtype=ds.vec6, device=device)
        rods.residual = wp.zeros(G, dtype=float, device=device)
        rods.iterations_used = wp.zeros(G, dtype=int, device=device)
        rods.contact_normal = wp.zeros((G, N), dtype=wp.vec3, device=device)
        rods.x_solve = wp.zeros((G, N), dtype=wp.vec3, device=device)
        self.arrays = rods
        self.contact_shift = wp.zeros(G * N, dtype=wp.vec3, device=device)

        params = ds.RodParams()
        params.iterations = config.direct_iterations
        params.tolerance = config.direct_tolerance
        params.dt = config.substep_dt
        params.damping = config.damping
        params.radius = config.particle_radius
        params.rest_speed = config.rest_speed
        self.params = params

    # ---------------------------------------------------------------------------------------------- state
    def positions_solver(self) -> np.ndarray:
        """[G, N, 3] m, solver frame, float64 (anchor + relative position)."""
        return self.anchor64[:, None] + self.arrays.x.numpy().astype(np.float64)

    def frames(self) -> np.ndarray:
        """[G, N - 1, 4] segment frames (xyzw), solver frame."""
        return self.arrays.q.numpy()[:, :-1].copy()

    def angular_velocities(self) -> np.ndarray:
        """[G, N - 1, 3] rad/s, solver frame."""
        return self.arrays.omega.numpy()[:, :-1].copy()

    def residuals(self) -> np.ndarray:
        """[G] the largest constraint residual of each strand after its last substep's solve: strain for
        stretch-shear, rad (Darboux residual x l_bar) for bend-twist."""
        return self.arrays.residual.numpy().copy()

    def iterations_used(self) -> np.ndarray:
        """[G] Newton iterations each strand's last substep ran."""
        return self.arrays.iterations_used.numpy().copy()

    def get(self) -> dict[str, np.ndarray]:
        """A copy of the rod-only dynamic state (relative positions, frames, angular velocities)."""
        a = self.arrays
        return {"x_rel": a.x.numpy().copy(), "q": a.q.numpy().copy(), "omega": a.omega.numpy().copy()}

    def state_for_positions(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        """The rod state (`get`'s form) of the strands placed at positions [G, N, 3] m, solver frame, at rest:
        each segment's current frame turned by the least rotation onto the segment's new direction (its twist
        about the segment kept), no angular velocity."""
        x = np.asarray(positions, np.float64).reshape(self.num_strands, self.num_vertices, 3)
        old = self.positions_solver()
        q = self.arrays.q.numpy().astype(np.float64)
        t0, t1 = (_unit(np.diff(p, axis=1)) for p in (old, x))
        turn = np.concatenate([np.cross(t0, t1), 1.0 + np.sum(t0 * t1, axis=-1, keepdims=True)], axis=-1)
        back = turn[..., 3] < 1e-9  # a segment turned right round: a half-turn about any normal of t0
        turn[back] = np.concatenate([_unit(np.cross(t0[back], _least_axis(t0[back]))), np.zeros((back.sum(), 1))], 1)
        turn /= np.linalg.norm(turn, axis=-1, keepdims=True)
        q[:, :-1] = qmul(turn, q[:, :-1])
        q[:, :-1] /= np.linalg.norm(q[:, :-1], axis=-1, keepdims=True)
        x_rel = (x - self.anchor64[:, None]).astype(np.float32)
        return {"x_rel": x_rel, "q": q.astype(np.float32), "omega": np.zeros_like(self.arrays.omega.numpy())}

    def set(self, state: dict[str, np.ndarray]) -> None:
        a = self.arrays
        a.x.assign(state["x_rel"])
        a.q.assign(state["q"])
        a.omega.assign(state["omega"])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _least_axis(v: np.ndarray) -> np.ndarray:
    """[M, 3] the coordinate axis least aligned with each v [M, 3]."""
    return np.eye(3)[np.argmin(np.abs(v), axis=-1)]


def launch_rod_step(solver: HairSolver) -> None:
    """One step of every world with Cosserat strands: per substep, poses, prediction, inter-strand contacts,
    the direct solve with head and comb contacts and the velocity update; then gravity scheduling."""
    cfg = solver.config
    rods: CosseratRods = solver.rods
    W, S, N = solver.num_worlds, solver.num_strands, solver.num_vertices
    G = W * S
    dev = solver.device
    solver.tool_impulse.zero_()
    x2d = solver.x.reshape((G, N))
    xs2d = solver.x_start.reshape((G, N))

    def launch(kernel, dim, *inputs):
        wp.launch(kernel, dim=dim, device=dev, inputs=list(inputs))

    for k in range(cfg.substeps):
        a0, a1 = k / cfg.substeps, (k + 1) / cfg.substeps
        launch_substep_poses(solver, a0, a1)
        launch(
            ds.integrate_rods,
            (G, N),
            rods.arrays,
            solver.v,
            solver.x,
            solver.x_start,
            solver.gravity_on,
            solver.paused,
            solver.head_pose0,
            solver.head_pose1,
            solver.contacts.depth,
            solver.gravity,
            rods.params,
            a1,
            S,
        )
        launch_prepare(solver)
        grid = launch_inter_strand_contacts(solver)
        if grid is not None:
            rods.contact_shift.zero_()
            launch(
                contacts.apply_contact_deltas,
                G * N,
                rods.contact_shift,
                solver.inv_mass,
                grid.delta,
                grid.hits,
                grid.sorted.slot_of,
                cfg.relaxation,
                grid.strides,
                solver.awake,
                N,
            )
            launch(ds.add_contact_shift, (G, N), rods.arrays, rods.contact_shift, solver.x, solver.paused)
        launch(
            ds.solve_rods,
            G,
            rods.arrays,
            x2d,
            xs2d,
            solver.v,
            solver.gravity_on,
            solver.paused,
            solver.head_collider,
            solver.tool_collider,
            solver.tool_active,
            solver.poses,
            solver.contacts,
            solver.tool_impulse,
            solver.speed_capped,
            rods.params,
            S,
        )
    launch_step_end(solver)
