"""Mechanical energy of a `HairSolver`'s Cosserat strands: kinetic (vertices and segment rotation), elastic
(stretch-shear and bend-twist, from the same compliances the solve uses) and gravitational, J."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hairbot.errors import ConfigError
from hairbot.sim.physical.frames import darboux, qconj, qrotate

if TYPE_CHECKING:
    from hairbot.sim.solver import HairSolver

__all__ = ["strand_energy"]


def strand_energy(solver: HairSolver) -> dict[str, np.ndarray]:
    """Energies [W, S] J of every strand: 'kinetic', 'stretch', 'bend', 'gravity' (relative to the solver
    frame's origin) and 'total'. Raises ConfigError for a solver without Cosserat strands."""
    rods = solver.rods
    if rods is None:
        raise ConfigError("strand_energy: the solver has no Cosserat strands (SimConfig.strand_model 'xpbd')")
    W, S, N = solver.num_worlds, solver.num_strands, solver.num_vertices
    a = rods.arrays
    props = rods.properties
    x = rods.positions_solver()  # [G, N, 3]
    v = solver.v.numpy().astype(np.float64).reshape(W * S, N, 3)
    q = a.q.numpy().astype(np.float64)[:, :-1]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    omega = a.omega.numpy().astype(np.float64)[:, :-1]
    mass = 1.0 / props.inv_mass
    inertia = 1.0 / props.inv_inertia[:, :-1]
    omega_mat = qrotate(qconj(q), omega)  # body frame
    kinetic = 0.5 * (mass * np.sum(v**2, axis=-1)).sum(axis=1)
    kinetic += 0.5 * (inertia * omega_mat**2).sum(axis=(1, 2))
    seg = a.rest_length.numpy().astype(np.float64)[:, :-1]
    d3 = qrotate(q, np.broadcast_to([0.0, 0.0, 1.0], q.shape[:-1] + (3,)))
    strain = np.diff(x, axis=1) / seg[..., None] - d3  # world frame
    strain_mat = qrotate(qconj(q), strain)
    stretch = 0.5 * (strain_mat**2 / props.stretch_compliance[:, :-1]).sum(axis=(1, 2))
    lbar = a.joint_length.numpy().astype(np.float64)[:, : N - 2]
    curvature = darboux(q, lbar) - a.darboux.numpy().astype(np.float64)[:, : N - 2]
    bend = 0.5 * (curvature**2 / props.bend_compliance[:, : N - 2]).sum(axis=(1, 2))
    g = solver.gravity.numpy().astype(np.float64)  # [W, 3] solver frame
    height = np.einsum("wsnj,wj->wsn", x.reshape(W, S, N, 3), g)
    gravity = -(mass.reshape(W, S, N) * height).sum(axis=-1)
    out = {
        "kinetic": kinetic.reshape(W, S),
        "stretch": stretch.reshape(W, S),
        "bend": bend.reshape(W, S),
        "gravity": gravity,
    }
    out["total"] = out["kinetic"] + out["stretch"] + out["bend"] + out["gravity"]
    return out
