"""Converged references for the `physical` preset's validation: the Euler-Bernoulli cantilever and the planar
dynamics of a clamped Kirchhoff strand integrated to tight tolerances.

`planar_cantilever` integrates the same discrete strand as the Cosserat solver (lumped vertex masses, the
segments' rotary inertia, discrete Darboux bending energy on the same joint lengths, Kelvin-Voigt bending
damping) but inextensible and unshearable, in segment angles, with an adaptive 8th-order Runge-Kutta method
(scipy DOP853, rtol 1e-10): its error in time is negligible, so the difference to a solver run measures that
solver's time-stepping and iteration error. Lengths m, times s, angles rad.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from hairbot.sim.material import Material, joint_lengths

__all__ = ["cantilever_sag", "horizontal_cantilever", "planar_cantilever"]


def cantilever_sag(material: Material, length: float, gravity: float) -> float:
    """Euler-Bernoulli tip deflection q L^4 / (8 E I) of a clamped strand of free length `length` m under
    its own weight (q = rho A g), m."""
    q = material.linear_density * abs(gravity)
    return q * length**4 / (8.0 * material.youngs_modulus * material.second_moment)


def horizontal_cantilever(vertices: int, segment: float, direction=(1.0, 0.0, 0.0), origin=(0.0, 0.0, 0.0)):
    """[vertices, 3] m: a straight horizontal strand from `origin` along `direction` (clamped by its first
    segment, its free length is (vertices - 2) x segment)."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    return np.asarray(origin, np.float64) + np.outer(segment * np.arange(vertices), d)


def planar_cantilever(
    material: Material, vertices: int, segment: float, gravity: float, times: np.ndarray
) -> np.ndarray:
    """Tip positions [len(times), 2] (along the strand, up) m of a straight horizontal strand of `vertices`
    vertices `segment` m apart, first segment clamped, released from rest at t = 0 under gravity (m/s^2,
    negative: down)."""
    N, ds = vertices, segment
    n = N - 2  # free segments 1..N-2
    seg = np.full((1, N - 1), ds)
    lbar = joint_lengths(seg, 1)[0]  # joints 0..N-3
    m_seg = material.linear_density * ds
    mass = np.full(N, m_seg)
    mass[-1] = 0.5 * m_seg
    inertia = m_seg * (material.radius**2 / 4.0 + ds**2 / 12.0)
    EI = material.youngs_modulus * material.second_moment
    tau = material.bend_damping
    # beyond[j, k]: mass of the vertices past segments j and k (free segment indices 0..n-1 = segments 1..n).
    seg_index = np.arange(1, n + 1)
    tail = np.array([mass[s + 1 :].sum() for s in seg_index])
    beyond = tail[np.maximum.outer(np.arange(n), np.arange(n))]

    def rhs(_t, y):
        phi, dphi = y[:n], y[n:]
        diff = phi[None, :] - phi[:, None]  # phi_k - phi_j
        M = beyond * ds * ds * np.cos(diff) + np.eye(n) * inertia
        Q = beyond * ds * ds * np.sin(diff) @ (dphi**2)
        Q += tail * gravity * ds * np.cos(phi)  # -dV/dphi, V = -sum m gravity z
        angles = np.concatenate([[0.0], phi])  # the clamped segment 0 at angle 0
        rates = np.concatenate([[0.0], dphi])
        rel = np.diff(angles)  # joints 0..n-1
        rel_rate = np.diff(rates)
        s, c = np.sin(rel / 2.0), np.cos(rel / 2.0)
        moment = (EI / lbar) * (2.0 * s * c + tau * c * c * rel_rate)  # dE/d rel (+ damping)
        torque = np.zeros(n + 1)
        torque[:-1] -= moment
        torque[1:] += moment
        Q -= torque[1:]
        return np.concatenate([dphi, np.linalg.solve(M, Q)])

    y0 = np.zeros(2 * n)
    times = np.asarray(times, np.float64)
    sol = solve_ivp(rhs, (0.0, float(times[-1])), y0, method="DOP853", t_eval=times, rtol=1e-10, atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"planar_cantilever: the reference integration failed: {sol.message}")
    phi = sol.y[:n].T  # [T, n]
    tip = ds * np.stack([1.0 + np.cos(phi).sum(axis=1), np.sin(phi).sum(axis=1)], axis=1)
    return tip
