"""`HairSolver`: owns the Warp arrays of B hair worlds and advances them one step at a time.

A world is one head with its hair and one comb. All worlds share the strand count S and vertex count N and
are stepped by the same launches (batched); rest data is per particle, so worlds may hold different
hairstyles. Roots follow each world's head pose (`set_head_pose`), and the comb follows `set_tool`,
interpolated across the substeps of a step. On CUDA the whole step is captured once in a CUDA graph and
replayed (where Warp's memory pool is on: the default; `SolverOptions.use_graph`).

Internally each world is simulated in its *solver frame*: the world frame re-centred on that world's initial
head pose, so positions stay near the origin, where float32 resolves them finely: far from the origin the
rounding of every constraint projection makes resting hair creep. Inputs and outputs are converted at the
boundary (`set_tool`, `set_head_pose`, `positions`, `tool_force`). Positions in m, velocities in m/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import warp as wp

from hairbot.errors import ConfigError, SimulationDiverged
from hairbot.head import HeadModel, default_head
from hairbot.sim import contacts, device_data, kernels
from hairbot.sim.config import SimConfig
from hairbot.sim.frames import matrix, pose7
from hairbot.sim.inputs import HairInputError, check_poses, check_positions, scaled_twist_gap, world_gaps
from hairbot.sim.launch import launch_step
from hairbot.sim.material import Material
from hairbot.sim.options import SolverOptions, with_legacy_keywords
from hairbot.sim.rest_data import strand_angles

__all__ = [
    "DIVERGENCE_LIMIT_M",
    "HairInputError",
    "HairSolver",
    "SolverOptions",
    "SolverState",
    "scaled_twist_gap",
    "strand_angles",
]

DIVERGENCE_LIMIT_M = 5.0
"""A particle farther than this from its head, m, counts as diverged."""


@dataclass(frozen=True)
class SolverState:
    """A snapshot of the dynamic state (for rewinding a rollout)."""

    positions: np.ndarray  # [W, S, N, 3] m, solver frame (see the module docstring)
    velocities: np.ndarray  # [W, S, N, 3] m/s, solver frame
    gravity_on: np.ndarray  # [W, S] int32
    resting: np.ndarray  # [W, S] int32: strands at rest after the last substep (they sleep, see SimConfig)
    head_pose: np.ndarray  # [W, 7] (px, py, pz, qx, qy, qz, qw)
    tool: np.ndarray  # [W, 7] (tip xyz, axis xyz, active)
    steps: int
    rods: dict | None = None  # Cosserat strands only: root-relative positions, frames, angular velocities


class HairSolver:
    """XPBD strand solver for B worlds.

    rest_positions: [S, N, 3] or [B, S, N, 3] m in the head frame, root first (the rest shape: rest lengths,
    rest angles and root anchors come from it). config: the physics (None: the "cpu-small" preset).
    twist_gap: one int or one per world, given for the paper's 100-vertex strands and scaled to N (see
    `scaled_twist_gap`); None takes `config.twist_gap`. head: the head model (None: `default_head()`).
    device: a Warp device ("cpu", "cuda:0"; None: Warp's default). T_world_head: [4, 4] or [B, 4, 4], the
    heads' initial poses (None: identity). options: how the kernels run (`SolverOptions`); its fields are
    also accepted as keyword arguments (deprecated). material: with `SimConfig.strand_model` 'cosserat',
    one `Material` for every strand, one per strand or one per strand of every world (None: the default
    wisp, `hairbot.sim.material.WISP`).
    """

    def __init__(
        self,
        rest_positions: np.ndarray,
        config: SimConfig | None = None,
        *,
        twist_gap: int | Sequence[int] | None = None,
        head: HeadModel | None = None,
        device: str | None = None,
        T_world_head: np.ndarray | None = None,
        options: SolverOptions | None = None,
        material: Material | Sequence[Material] | None = None,
        **legacy_options,
    ):
        self.config = (config or SimConfig.preset("cpu-small")).validate()
        self.options = opts = with_legacy_keywords(options, legacy_options)
        rest = check_positions(rest_positions)
        self.num_worlds, self.num_strands, self.num_vertices = rest.shape[:3]
        W, S, N = self.num_worlds, self.num_strands, self.num_vertices
        self.head = head or default_head()
        self.device = wp.get_device(device)
        gaps = world_gaps(twist_gap if twist_gap is not None else self.config.twist_gap, W, N)
        self.twist_gaps = gaps
        self.steps = 0

        cfg = self.config
        seg = np.linalg.norm(np.diff(rest, axis=2), axis=-1)  # [W, S, N-1]
        share = np.zeros((W, S, N))
        share[..., :-1] += 0.5 * seg
        share[..., 1:] += 0.5 * seg
        inv_mass = 1.0 / (cfg.linear_density * share)
        inv_mass[..., : cfg.pinned_vertices] = 0.0
        self.rods = None
        if cfg.strand_model == "cosserat":
            from hairbot.sim.physical.rods import CosseratRods

            self.rods = CosseratRods(rest, material, cfg, cfg.pinned_vertices, wp.get_device(device))
            inv_mass = self.rods.inv_mass64.reshape(W, S, N)
        elif material is not None:
            raise ConfigError("material: used only with SimConfig.strand_model 'cosserat' (the physical preset)")
        rest_length = np.zeros((W, S, N))
        rest_length[..., :-1] = seg
        rest_bend = strand_angles(rest, 1)
        rest_twist = np.stack([strand_angles(rest[w], gaps[w]) for w in range(W)])

        T = np.broadcast_to(np.eye(4) if T_world_head is None else np.asarray(T_world_head, float), (W, 4, 4))
        check_poses(T, W)
        self.T_world_solver = T.copy()  # [W, 4, 4]: each world's initial head pose
        self._R_ws = T[:, :3, :3].copy()
        self._t_ws = T[:, :3, 3].copy()
        origin = pose7(np.tile(np.eye(4), (W, 1, 1)))  # the head starts at the solver frame's origin

        dev = self.device
        P = W * S * N

        def vec3(a: np.ndarray) -> wp.array:
            return wp.array(np.ascontiguousarray(a, dtype=np.float32).reshape(-1, 3), dtype=wp.vec3, device=dev)

        def scalar(a: np.ndarray, dtype=float) -> wp.array:
            return wp.array(np.ascontiguousarray(a).reshape(-1), dtype=dtype, device=dev)

        self.x = vec3(rest)
        self.v = wp.zeros(P, dtype=wp.vec3, device=dev)
        self.x_start = wp.zeros(P, dtype=wp.vec3, device=dev)
        self.inv_mass = scalar(inv_mass.astype(np.float32))
        self.rest_length = scalar(rest_length.astype(np.float32))
        self.rest_bend = scalar(rest_bend.astype(np.float32))
        self.rest_twist = scalar(rest_twist.astype(np.float32))
        self.rest_head = vec3(rest)
        self.twist_gap = scalar(np.repeat(np.asarray(gaps, np.int32), S), dtype=int)
        gravity_on = np.full(W * S, 1 if cfg.gravity_mode == "always" else 0, dtype=np.int32)
        self.gravity_on = scalar(gravity_on, dtype=int)
        # Sleeping strands (SimConfig.sleep_at_rest): every strand is solved at least once before it may rest.
        self.resting = wp.zeros(W * S, dtype=int, device=dev)
        self.awake = wp.zeros(W * S, dtype=int, device=dev)

        self.head_pose0 = wp.array(origin.astype(np.float32), dtype=wp.transform, device=dev)
        self.head_pose1 = wp.array(origin.astype(np.float32), dtype=wp.transform, device=dev)
        far = np.tile(np.array([0.0, 0.0, 100.0], np.float32), (W, 1))
        up = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (W, 1))
        self.tool_tip0, self.tool_tip1 = vec3(far), vec3(far)
        self.tool_axis0, self.tool_axis1 = vec3(up), vec3(up)
        self.paused = wp.zeros(W, dtype=int, device=dev)
        self._paused_host = np.zeros(W, dtype=bool)
        self.tool_active = wp.zeros(W, dtype=int, device=dev)
        self._tool_active_host = np.zeros(W, dtype=np.int32)  # mirror: no device read-back per step
        self.tool_impulse = wp.zeros(W, dtype=wp.vec3, device=dev)
        self.speed_capped = wp.zeros(W * S * N, dtype=int, device=dev)  # [P] 1: slowed by max_speed
        self.ftl_shift = wp.zeros(P, dtype=wp.vec3, device=dev)  # [P] m: each vertex's shift in this substep's sweep
        self.diverged = wp.zeros(W, dtype=int, device=dev)
        self.gravity = vec3(np.einsum("wji,j->wi", self._R_ws, np.asarray(cfg.gravity, float)))
        self._solver_from_world = wp.array(
            pose7(np.linalg.inv(self.T_world_solver)).astype(np.float32), dtype=wp.transform, device=dev
        )

        self.contacts = device_data.contact_record(P, dev)
        self.poses = device_data.substep_poses(W, dev)
        self.head_collider = device_data.head_collider(self.head, rest, cfg, dev)
        self.tool_collider, self.comb_passes_over = device_data.tool_collider(rest, cfg, dev)

        self.contact_grid = None
        if cfg.inter_strand_contacts:
            strides = contacts.contact_strides(rest, cfg.particle_radius, cfg.contact_spacing)
            members = contacts.strided_members(strides[:S], N)  # the first world's
            cells = opts.contact_cells_per_reach or contacts.cells_per_reach(
                rest.reshape(-1, 3)[members],
                cfg.particle_radius,
                int(contacts.members_per_strand(strides, N).sum()),
                self.device.is_cuda,
            )
            self.contact_grid = contacts.ContactGrid(W, S, N, cfg.particle_radius, dev, cells, strides)

        # Threads per strand in the constraint solve: one warp on CUDA by default; one on the CPU, whose
        # blocks are one thread.
        self.lanes_per_strand = (opts.lanes_per_strand or 32) if self.device.is_cuda else 1
        self.solve_registers = opts.solve_registers if self.device.is_cuda else None
        self.split_sweep = opts.split_sweep
        self._strand_rows = [a.reshape((W * S, N)) for a in (self.x, self.x_start, self.inv_mass, self.rest_length)]
        """[strands, N] views of the state the split sweep walks strand by strand (`kernels.sweep_strands`)."""
        rows = self.contact_grid.rows if self.contact_grid is not None else 1
        self.contact_threads = opts.contact_threads or (rows if self.device.is_cuda else 1)
        if not 1 <= self.contact_threads <= rows:
            raise ConfigError(
                f"SolverOptions.contact_threads: expected 1..{rows} (the rows of contact cells around "
                f"a particle), got {self.contact_threads}"
            )
        self._strand_params = device_data.strand_solve_params(cfg)
        # The captured step allocates stream-ordered temporaries (the contact grid's sort and scan): a CUDA
        # graph can hold those only with Warp's memory pool, on by default where the driver has one.
        pooled = self.device.is_cuda and wp.is_mempool_enabled(self.device)
        if opts.use_graph and self.device.is_cuda and not pooled:
            raise ConfigError(
                f"SolverOptions.use_graph: capturing the step needs Warp's memory pool on {self.device} "
                "(wp.set_mempool_enabled(device, True)), which is off; pass use_graph=False"
            )
        self._use_graph = pooled and opts.use_graph is not False
        self._graph = None

    # ------------------------------------------------------------------------------------------ inputs
    def set_tool(
        self, tip: np.ndarray, axis: np.ndarray, active: bool | np.ndarray = True, teleport: bool = False
    ) -> None:
        """Comb pose at the END of the next step, world frame: tip [B, 3] m, axis [B, 3] (tip -> flange).
        The comb sweeps from its previous pose over the step's substeps; `teleport` places it without a sweep.
        """
        W = self.num_worlds
        tip = np.broadcast_to(np.asarray(tip, dtype=np.float64), (W, 3))
        axis = np.broadcast_to(np.asarray(axis, dtype=np.float64), (W, 3))
        if not (np.isfinite(tip).all() and np.isfinite(axis).all()):
            raise HairInputError("tool pose holds non-finite values")
        norm = np.linalg.norm(axis, axis=1, keepdims=True)
        if (norm < 1e-9).any():
            raise HairInputError("tool axis has zero length")
        act = np.broadcast_to(np.asarray(active, dtype=np.int32), (W,))
        tip_s = np.einsum("wji,wj->wi", self._R_ws, tip - self._t_ws)
        axis_s = np.einsum("wji,wj->wi", self._R_ws, axis / norm)
        self.tool_tip1.assign(tip_s.astype(np.float32))
        self.tool_axis1.assign(axis_s.astype(np.float32))
        was_active = self._tool_active_host.copy()
        if not np.array_equal(act, was_active):
            self.tool_active.assign(act)
            self._tool_active_host = act.copy()
        if teleport or not was_active.any():
            wp.copy(self.tool_tip0, self.tool_tip1)
            wp.copy(self.tool_axis0, self.tool_axis1)

    def set_tool_from_device(self, tip: wp.array, axis: wp.array) -> None:
        """Comb poses already on the solver's device (e.g. MuJoCo Warp site poses): [B] vec3 each, world
        frame, axis unit tip -> flange; no host round trip, so it can sit inside a captured graph. The comb
        must have been placed with `set_tool` once (so the sweep has a start)."""
        if tip.shape != (self.num_worlds,) or axis.shape != (self.num_worlds,):
            raise HairInputError(f"tool arrays must be [{self.num_worlds}] vec3, got {tip.shape} and {axis.shape}")
        wp.launch(
            kernels.world_to_solver,
            dim=self.num_worlds,
            device=self.device,
            inputs=[self._solver_from_world, tip, axis, self.tool_tip1, self.tool_axis1],
        )

    def set_head_pose(self, T_world_head: np.ndarray) -> None:
        """Head pose at the END of the next step: [B, 4, 4] or [4, 4]. Roots move with it."""
        T = np.broadcast_to(np.asarray(T_world_head, dtype=np.float64), (self.num_worlds, 4, 4))
        check_poses(T, self.num_worlds)
        T_solver_head = np.linalg.inv(self.T_world_solver) @ T
        self.head_pose1.assign(pose7(T_solver_head).astype(np.float32))

    def set_paused(self, paused: bool | np.ndarray) -> None:
        """Pause worlds ([B] bool, or one bool for all): a paused world's time stands still while the others
        step (positions, velocities and gravity flags kept, no comb force), and costs little (its kernels
        return at once; its contact particles are still sorted into the grid): a batch whose worlds finish at
        different times stops simulating the finished ones. Its head and comb should not move while it is
        paused (its roots would jump to the new head pose on resuming)."""
        flags = np.broadcast_to(np.asarray(paused, dtype=bool), (self.num_worlds,))
        if not np.array_equal(flags, self._paused_host):
            self.paused.assign(flags.astype(np.int32))
            self._paused_host = flags.copy()

    def paused_worlds(self) -> np.ndarray:
        """[B] bool: the worlds `set_paused` paused."""
        return self._paused_host.copy()

    # -------------------------------------------------------------------------------------------- step
    def step(self) -> None:
        """Advance every world by `config.dt` (paused worlds stand still). Raises SimulationDiverged on a
        non-finite state."""
        launch = launch_step
        if self.rods is not None:
            from hairbot.sim.physical.rods import launch_rod_step as launch
        if self._use_graph:
            if self._graph is None:
                launch(self)  # compile kernels before capturing
                with wp.ScopedCapture(device=self.device) as capture:
                    launch(self)
                self._graph = capture.graph
            else:
                wp.capture_launch(self._graph)
        else:
            launch(self)
        self.steps += 1
        if self.steps % self.config.check_every == 0:
            self.check_finite()

    def check_finite(self) -> None:
        """Raise SimulationDiverged naming the first world with a non-finite or runaway particle."""
        self.diverged.zero_()
        per_world = self.num_strands * self.num_vertices
        wp.launch(
            kernels.find_divergence,
            dim=self.num_worlds * per_world,
            device=self.device,
            inputs=[self.x, self.head_pose1, DIVERGENCE_LIMIT_M, per_world, self.diverged],
        )
        bad = np.flatnonzero(self.diverged.numpy())
        if len(bad):
            raise SimulationDiverged(int(bad[0]), self.steps, f"{len(bad)} of {self.num_worlds} worlds")

    # ------------------------------------------------------------------------------------------ outputs
    def positions(self, frame: str = "head", worlds: Sequence[int] | None = None) -> np.ndarray:
        """[B, S, N, 3] m, in each world's head frame ("head") or the world frame ("world"); `worlds` (indices)
        copies and transforms only those, [len(worlds), S, N, 3]."""
        if frame == "world":
            T = self.T_world_solver
        elif frame == "head":
            T = np.linalg.inv(matrix(self.head_pose1.numpy().astype(np.float64)))  # T_head_solver
        else:
            raise ConfigError(f"frame must be 'head' or 'world', got {frame!r}")
        shape = (self.num_strands, self.num_vertices, 3)
        if self.rods is not None:  # root-relative state: finer than the absolute float32 copy
            index = list(range(self.num_worlds)) if worlds is None else [int(w) for w in worlds]
            if not all(0 <= w < self.num_worlds for w in index):
                raise ConfigError(f"worlds must lie in 0..{self.num_worlds - 1}, got {index}")
            x = self.rods.positions_solver().reshape(self.num_worlds, *shape)[index]
        elif worlds is None:
            index = list(range(self.num_worlds))
            x = self.x.numpy().reshape(self.num_worlds, *shape)
        else:
            index = [int(w) for w in worlds]
            if not all(0 <= w < self.num_worlds for w in index):
                raise ConfigError(f"worlds must lie in 0..{self.num_worlds - 1}, got {index}")
            per = self.num_strands * self.num_vertices
            x = np.zeros((len(index), *shape), np.float32)
            for k, w in enumerate(index):
                x[k] = self.x[w * per : (w + 1) * per].numpy().reshape(shape)
        R, t = T[index, :3, :3], T[index, :3, 3]
        return (np.einsum("wij,wsnj->wsni", R, x.astype(np.float64)) + t[:, None, None]).astype(np.float32)

    def T_world_head(self) -> np.ndarray:
        """[B, 4, 4] current head poses (world frame)."""
        return self.T_world_solver @ matrix(self.head_pose1.numpy().astype(np.float64))

    def tool_force(self) -> np.ndarray:
        """[B, 3] N, mean force of the hair on the comb over the last step (world frame)."""
        cfg = self.config
        f_solver = -self.tool_impulse.numpy().astype(np.float64) / (cfg.substep_dt * cfg.dt)
        return np.einsum("wij,wj->wi", self._R_ws, f_solver)

    def particle_speeds(self) -> np.ndarray:
        """[B, S * N] m/s: how fast each particle moved over the last substep (its displacement / substep_dt,
        solver frame). Not the stored velocities `v`: with the follow-the-leader correction
        (`SimConfig.ftl_velocity_correction`) those carry a part along the strand that the sweep takes back every
        substep, so hair at rest on the head keeps a non-zero `v`."""
        moved = self.x.numpy() - self.x_start.numpy()
        return (np.linalg.norm(moved, axis=1) / self.config.substep_dt).reshape(self.num_worlds, -1)

    def speed_capped_count(self) -> np.ndarray:
        """[B] int: particles of each world that `SimConfig.max_speed` slowed at least once since the solver was
        made or `reset_speed_capped` was called."""
        flags = self.speed_capped.numpy().reshape(self.num_worlds, -1)
        return flags.sum(axis=1).astype(np.int64)

    def reset_speed_capped(self) -> None:
        """Start counting `speed_capped_count` afresh."""
        self.speed_capped.zero_()

    def gravity_flags(self) -> np.ndarray:
        """[B, S] bool: strands whose gravity is on."""
        return self.gravity_on.numpy().reshape(self.num_worlds, self.num_strands).astype(bool)

    def rest_positions(self) -> np.ndarray:
        """[B, S, N, 3] m, head frame."""
        return self.rest_head.numpy().reshape(self.num_worlds, self.num_strands, self.num_vertices, 3)

    def get_state(self) -> SolverState:
        """A copy of the dynamic state of every world (see `set_state`)."""
        tool = np.concatenate(
            [self.tool_tip1.numpy(), self.tool_axis1.numpy(), self.tool_active.numpy()[:, None]], axis=1
        )
        shape = (self.num_worlds, self.num_strands, self.num_vertices, 3)
        return SolverState(
            positions=self.x.numpy().reshape(shape).copy(),
            velocities=self.v.numpy().reshape(shape).copy(),
            gravity_on=self.gravity_on.numpy().reshape(self.num_worlds, self.num_strands).copy(),
            resting=self.resting.numpy().reshape(self.num_worlds, self.num_strands).copy(),
            head_pose=self.head_pose1.numpy().copy(),
            tool=tool,
            steps=self.steps,
            rods=None if self.rods is None else self.rods.get(),
        )

    def set_state(self, state: SolverState) -> None:
        """Rewind every world to `state` (from `get_state` of a solver of the same shape). Cosserat strands
        given a state without rod data (positions only: an 'xpbd' solver's state, settled or loaded hair) get
        frames turned onto the given segments and no spin (`CosseratRods.state_for_positions`)."""
        shape = (self.num_worlds, self.num_strands, self.num_vertices, 3)
        if state.positions.shape != shape:
            raise HairInputError(f"state positions shape {state.positions.shape} != solver shape {shape}")
        self.x.assign(state.positions.reshape(-1, 3))
        if self.rods is not None:
            rods = state.rods if state.rods is not None else self.rods.state_for_positions(state.positions)
            self.rods.set(rods)
        self.v.assign(state.velocities.reshape(-1, 3))
        self.gravity_on.assign(state.gravity_on.reshape(-1))
        # A strand given velocities is no longer at rest.
        still = ~state.velocities.reshape(self.num_worlds, self.num_strands, -1).any(axis=-1)
        self.resting.assign((state.resting.astype(bool) & still).astype(np.int32).reshape(-1))
        self.head_pose0.assign(state.head_pose)
        self.head_pose1.assign(state.head_pose)
        for arr0, arr1, cols in (
            (self.tool_tip0, self.tool_tip1, slice(0, 3)),
            (self.tool_axis0, self.tool_axis1, slice(3, 6)),
        ):
            arr0.assign(state.tool[:, cols])
            arr1.assign(state.tool[:, cols])
        self._tool_active_host = state.tool[:, 6].astype(np.int32)
        self.tool_active.assign(self._tool_active_host)
        self.steps = state.steps
