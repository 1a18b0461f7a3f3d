"""The launch sequence of one `HairSolver` step: the Warp kernels each substep runs, in order, on the solver's
arrays (read and written in place, never reallocated)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import warp as wp

from hairbot.sim import contacts, kernels

if TYPE_CHECKING:
    from hairbot.sim.solver import HairSolver


def launch_step(solver: HairSolver) -> None:
    """Launch one step of every world: per substep, integrate, prepare, inter-strand contacts, the strand
    solve (and the split sweep); then gravity scheduling. Captured whole into a CUDA graph by `HairSolver.step`."""
    cfg = solver.config
    W, S, N = solver.num_worlds, solver.num_strands, solver.num_vertices
    P, G = W * S * N, W * S
    h = cfg.substep_dt
    dev = solver.device
    solver.tool_impulse.zero_()
    lanes = solver.lanes_per_strand
    solve_strands = kernels.solve_strands(
        N, fast_math=dev.is_cuda, max_registers=solver.solve_registers, split_sweep=solver.split_sweep
    )

    def launch(kernel, dim, *inputs):
        wp.launch(kernel, dim=dim, device=dev, inputs=list(inputs))

    for k in range(cfg.substeps):
        a0, a1 = k / cfg.substeps, (k + 1) / cfg.substeps
        launch_substep_poses(solver, a0, a1)
        launch(
            kernels.integrate,
            P,
            solver.x,
            solver.v,
            solver.x_start,
            solver.inv_mass,
            solver.rest_head,
            solver.gravity_on,
            solver.paused,
            solver.head_pose0,
            solver.head_pose1,
            solver.contacts.depth,
            solver.gravity,
            cfg.damping,
            h,
            a1,
            N,
            S,
        )
        launch_prepare(solver)
        grid = launch_inter_strand_contacts(solver)
        if grid is not None:
            launch(
                contacts.apply_contact_deltas,
                P,
                solver.x,
                solver.inv_mass,
                grid.delta,
                grid.hits,
                grid.sorted.slot_of,
                cfg.relaxation,
                grid.strides,
                solver.awake,
                N,
            )
        wp.launch(
            solve_strands,
            dim=(G, lanes),
            block_dim=lanes,
            device=dev,
            inputs=[
                solver.x,
                solver.x_start,
                solver.v,
                solver.inv_mass,
                solver.rest_length,
                solver.rest_bend,
                solver.rest_twist,
                solver.twist_gap,
                solver.gravity_on,
                solver.paused,
                solver.head_collider,
                solver.tool_collider,
                solver.tool_active,
                solver.poses,
                solver.contacts,
                solver.ftl_shift,
                solver.tool_impulse,
                solver.speed_capped,
                solver._strand_params,
                solver.resting,
                solver.awake,
                S,
                lanes,
            ],
        )
        if solver.split_sweep:
            _sweep_and_finish(solver, G, N)
    launch_step_end(solver)


def launch_substep_poses(solver: HairSolver, a0: float, a1: float) -> None:
    """Head and tool poses of every world at the substep's start and end fractions a0, a1 of the step."""
    wp.launch(
        kernels.interpolate_poses,
        dim=solver.num_worlds,
        device=solver.device,
        inputs=[
            solver.head_pose0,
            solver.head_pose1,
            solver.tool_tip0,
            solver.tool_axis0,
            solver.tool_tip1,
            solver.tool_axis1,
            a0,
            a1,
            solver.poses,
        ],
    )


def launch_prepare(solver: HairSolver) -> None:
    """Clear the awake flags and mark the particles the solve and contacts must visit this substep."""
    S, N = solver.num_strands, solver.num_vertices
    solver.awake.zero_()
    wp.launch(
        kernels.prepare_solve,
        dim=solver.num_worlds * S * N,
        device=solver.device,
        inputs=[
            solver.x_start,
            solver.gravity_on,
            solver.paused,
            solver.tool_collider,
            solver.tool_active,
            solver.head_pose0,
            solver.head_pose1,
            solver.poses,
            solver.config.particle_radius,
            solver.awake,
            N,
            S,
        ],
    )


def launch_inter_strand_contacts(solver: HairSolver):
    """Build the contact grid and collide it (the deltas stay in the grid); the grid, or None when
    inter-strand contacts are off."""
    grid = solver.contact_grid
    if grid is not None:
        cfg = solver.config
        grid.build(solver.x, solver.x_start, solver.inv_mass)
        grid.collide(cfg.particle_radius, cfg.hair_friction, solver.contact_threads)
    return grid


def launch_step_end(solver: HairSolver) -> None:
    """After the substeps: gravity scheduling (its mode 'scheduled') and the step's end poses become the next
    step's start poses."""
    cfg = solver.config
    if cfg.gravity_mode == "scheduled":
        wp.launch(
            kernels.schedule_gravity,
            dim=solver.num_worlds * solver.num_strands,
            device=solver.device,
            inputs=[
                solver.x,
                solver.rest_head,
                solver.head_pose1,
                solver.gravity_on,
                solver.paused,
                cfg.gravity_threshold,
                solver.num_vertices,
                solver.num_strands,
            ],
        )
    wp.copy(solver.head_pose0, solver.head_pose1)
    wp.copy(solver.tool_tip0, solver.tool_tip1)
    wp.copy(solver.tool_axis0, solver.tool_axis1)


def _sweep_and_finish(solver: HairSolver, G: int, N: int) -> None:
    """The split solve's follow-the-leader sweep (a thread per strand) and velocity update."""
    dev, S = solver.device, solver.num_strands
    if solver._strand_params.inextensible != 0:
        wp.launch(
            kernels.sweep_strands,
            dim=G,
            device=dev,
            inputs=[
                *solver._strand_rows,
                solver.head_collider,
                solver.tool_collider,
                solver.tool_active,
                solver.poses,
                solver.contacts,
                solver.ftl_shift,
                solver._strand_params,
                solver.paused,
                solver.awake,
                S,
            ],
        )
    wp.launch(
        kernels.finish_strands,
        dim=G * N,
        device=dev,
        inputs=[
            solver.x,
            solver.x_start,
            solver.v,
            solver.inv_mass,
            solver.contacts,
            solver.ftl_shift,
            solver.tool_impulse,
            solver.speed_capped,
            solver.gravity_on,
            solver.poses,
            solver._strand_params,
            solver.paused,
            solver.awake,
            solver.resting,
            N,
            S,
        ],
    )
