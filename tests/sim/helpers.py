"""Strands, configs and strokes the simulator tests share."""

from __future__ import annotations

import numpy as np

from hairbot.head import default_head
from hairbot.sim import HairSolver, SimConfig


def spiky_hair(strands: int = 40, vertices: int = 12, length: float = 0.06, seed: int = 0) -> np.ndarray:
    """Straight strands along the scalp normals: simple, valid (outside the head) test hair."""
    roots, normals = default_head().sample_surface(strands, np.random.default_rng(seed))
    t = np.linspace(0.0, length, vertices)
    return (roots[:, None] + normals[:, None] * t[None, :, None]).astype(np.float32)


def config(**changes) -> SimConfig:
    return SimConfig.preset("cpu-small").replace(gravity_mode="always", **changes)


def run(solver: HairSolver, steps: int) -> np.ndarray:
    for _ in range(steps):
        solver.step()
    return solver.positions()


def straight_strand_above_the_head(vertices: int, segment: float, axis: int = 0) -> np.ndarray:
    """[1, vertices, 3]: one straight strand from (0, 0, 0.6) along `axis`, far from the head."""
    strand = np.zeros((1, vertices, 3))
    strand[0, :, axis] = segment * np.arange(vertices)
    return strand + [0.0, 0.0, 0.6]


def comb_sweep(solver: HairSolver, hair: np.ndarray, steps: int) -> float:
    """A horizontal comb (axis x) swept front to back through the upper hair; returns the peak comb force."""
    top = hair[hair[..., 2] > np.quantile(hair[..., 2], 0.7)]
    centre = top.mean(axis=0)
    axis = np.array([1.0, 0.0, 0.0])
    peak = 0.0
    for k in range(steps + 1):
        tip = centre - 0.08 * axis + np.array([0.0, 0.1 - 0.2 * k / steps, 0.0])
        solver.set_tool(tip, axis, teleport=k == 0)
        if k:
            solver.step()
            peak = max(peak, float(np.linalg.norm(solver.tool_force(), axis=-1).max()))
    return peak


def scheduled(**changes) -> SimConfig:
    """cpu-small with the paper's gravity scheduling: undisturbed strands rest (and sleep)."""
    return SimConfig.preset("cpu-small").replace(**changes)
