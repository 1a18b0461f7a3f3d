"""`Material`: what a simulated strand is made of, in SI units, and the per-segment stiffnesses, masses and
inertias the `physical` preset's Cosserat rods derive from it.

Defaults and their sources:

- `KERATIN`, one human hair fibre: Young's modulus 3.5 GPa and torsional (shear) modulus 0.9 GPa at moderate
  humidity, density 1320 kg/m^3 (C. R. Robbins, "Chemical and Physical Behavior of Human Hair", 5th ed.,
  Springer 2012, ch. 9 and 10; the Super-Helices paper, Bertails et al., SIGGRAPH 2006, uses the same
  range), radius 40 um (diameters of 50-100 um; 80 um is typical).
- `Material.wisp(hairs)`: a guide strand of the simulator stands for a wisp of `hairs` fibres that bend
  independently (no cohesion). The wisp is the round rod with the fibres' total cross-section (radius
  r sqrt(n)), so its density and mass per length are the fibres'; its moduli are the fibre's divided by n,
  which makes its bending and twisting stiffness n times one fibre's, as n independent fibres have.
  `WISP` (n = 50, matching `SimConfig.force_linear_density`'s "about 50 real hairs") is the default of
  procedural styles and loaded hair files.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hairbot.errors import ConfigError, require

__all__ = ["KERATIN", "WISP", "Material", "RodProperties", "joint_lengths", "rod_properties", "strand_materials"]


@dataclass(kw_only=True, frozen=True)
class Material:
    """Elastic rod material of a strand, SI units. Give `shear_modulus` or `poisson_ratio` (G = E / (2 (1 + nu)))."""

    youngs_modulus: float
    """E, Pa: stretching and bending stiffness (EA, EI)."""
    radius: float
    """Radius of the simulated strand's round cross-section, m."""
    density: float
    """Mass density, kg/m^3."""
    shear_modulus: float | None = None
    """G, Pa: shear and twisting stiffness (kappa G A, G J); None: from `poisson_ratio`."""
    poisson_ratio: float | None = None
    """nu, used only when `shear_modulus` is None."""
    stretch_damping: float = 0.0
    """Kelvin-Voigt retardation time of stretch and shear, s (internal viscosity / modulus): the constraint
    force gains tau x stiffness x strain rate."""
    bend_damping: float = 0.0
    """Kelvin-Voigt retardation time of bending and twisting, s."""

    def __post_init__(self):
        self.validate()

    def validate(self) -> Material:
        """Check every field; raises ConfigError naming the field, what it expects and what it got."""
        need = functools.partial(require, self)
        for f in ("youngs_modulus", "radius", "density"):
            need(_positive(getattr(self, f)), f, "> 0 and finite")
        if self.shear_modulus is None and self.poisson_ratio is None:
            raise ConfigError("Material: give shear_modulus or poisson_ratio")
        if self.shear_modulus is not None:
            need(_positive(self.shear_modulus), "shear_modulus", "> 0 and finite")
        else:
            need(-1.0 < self.poisson_ratio <= 0.5, "poisson_ratio", "in (-1, 0.5]")
        for f in ("stretch_damping", "bend_damping"):
            need(math.isfinite(getattr(self, f)) and getattr(self, f) >= 0, f, ">= 0 s")
        return self

    @property
    def shear(self) -> float:
        """G, Pa (given, or from the Poisson ratio)."""
        if self.shear_modulus is not None:
            return float(self.shear_modulus)
        return float(self.youngs_modulus) / (2.0 * (1.0 + float(self.poisson_ratio)))

    @property
    def area(self) -> float:
        """Cross-section A = pi r^2, m^2."""
        return math.pi * self.radius**2

    @property
    def second_moment(self) -> float:
        """Area moment of inertia I = pi r^4 / 4, m^4 (bending about either axis; J = 2 I for twist)."""
        return math.pi * self.radius**4 / 4.0

    @property
    def linear_density(self) -> float:
        """Mass per length rho A, kg/m."""
        return self.density * self.area

    def replace(self, **changes) -> Material:
        return dataclasses.replace(self, **changes)

    @staticmethod
    def wisp(hairs: int = 50, fibre: Material | None = None) -> Material:
        """The guide strand standing for `hairs` independent fibres of `fibre` (default `KERATIN`): radius
        r sqrt(n), moduli / n (see the module docstring)."""
        if not (isinstance(hairs, int) and hairs >= 1):
            raise ConfigError(f"Material.wisp: hairs expected an int >= 1, got {hairs!r}")
        f = fibre or KERATIN
        return f.replace(
            youngs_modulus=f.youngs_modulus / hairs,
            shear_modulus=f.shear / hairs,
            poisson_ratio=None,
            radius=f.radius * math.sqrt(hairs),
        )


def _positive(value) -> bool:
    return isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0


KERATIN = Material(youngs_modulus=3.5e9, shear_modulus=0.9e9, radius=40e-6, density=1320.0)
"""One human hair fibre (sources in the module docstring)."""
WISP = Material.wisp(50)
"""The default simulated strand: a wisp of 50 keratin fibres (radius 0.28 mm, E 70 MPa, G 18 MPa)."""


def strand_materials(material: Material | Sequence[Material] | None, worlds: int, strands: int) -> list[Material]:
    """One Material per strand of every world, [worlds * strands] in particle order: `material` may be one
    for all (None: `WISP`), one per strand (used in every world) or one per strand of every world."""
    if material is None:
        material = WISP
    if isinstance(material, Material):
        return [material] * (worlds * strands)
    items = list(material)
    if not all(isinstance(m, Material) for m in items):
        bad = next(m for m in items if not isinstance(m, Material))
        raise ConfigError(f"material: expected Material items, got {type(bad).__name__}")
    if len(items) == strands:
        return items * worlds
    if len(items) == worlds * strands:
        return items
    raise ConfigError(f"material: expected 1, {strands} (per strand) or {worlds * strands} Materials, got {len(items)}")


def joint_lengths(rest_length: np.ndarray, pinned_segments: int) -> np.ndarray:
    """[G, N - 2] m: the strand length each bend-twist joint (between segments j and j + 1) stands for, half
    of each segment, but only the free half where segment j is pinned: the pinned root segment sits in the
    follicle, and the strand's curvature starts at its end (a clamped cantilever's sag is then Euler-
    Bernoulli's to O(1 / N^2); counting the pinned half makes it that of a strand half a segment longer)."""
    seg = np.asarray(rest_length, np.float64)
    lbar = 0.5 * (seg[:, :-1] + seg[:, 1:])
    lbar[:, :pinned_segments] = 0.5 * seg[:, 1 : pinned_segments + 1]
    return lbar


@dataclass(frozen=True)
class RodProperties:
    """Per-segment and per-vertex constants of G strands of N vertices (segment j joins vertices j, j + 1;
    bend-twist joint j joins segments j, j + 1), float64."""

    inv_mass: np.ndarray  # [G, N] 1/kg (lumped: half of each adjacent segment's mass)
    stretch_compliance: np.ndarray  # [G, N, 3] 1/N: segment j's (d1 shear, d2 shear, d3 stretch) 1 / (k l_j)
    bend_compliance: np.ndarray  # [G, N, 3] 1/(N m^2): joint j's (bend d1, bend d2, twist) 1 / (K l_bar_j)
    inv_inertia: np.ndarray  # [G, N, 3] 1/(kg m^2): segment j's principal inverse inertias (d1, d2, d3)
    damping: np.ndarray  # [G, 2] s: (stretch-shear, bend-twist) retardation times


SHEAR_COEFFICIENT = 4.0 / 3.0
"""alpha_c of the shear stiffness alpha_c G A of a round section (Gazzola et al. 2018, "Forward and inverse
problems in the mechanics of soft filaments", and PyElastica use 4/3); shear of a slender strand is tiny
whichever value it takes."""


def rod_properties(materials: Sequence[Material], rest_length: np.ndarray, joint_length: np.ndarray) -> RodProperties:
    """Stiffnesses, masses and inertias of each strand from its material, rest segment lengths
    rest_length [G, N - 1] m and the lengths of strand each bend-twist joint stands for, joint_length
    [G, N - 2] m (`joint_lengths`). Every value scales with the length it covers, so uneven segments keep the
    material's stiffness. A segment's rotational inertia is that of a solid cylinder about its centre,
    rho A l (r^2 / 4 + l^2 / 12) across and rho A l r^2 / 2 about its axis."""
    seg = np.asarray(rest_length, np.float64)
    G, S = seg.shape
    N = S + 1
    E = np.array([m.youngs_modulus for m in materials], np.float64)[:, None]
    Gm = np.array([m.shear for m in materials], np.float64)[:, None]
    r = np.array([m.radius for m in materials], np.float64)[:, None]
    rho = np.array([m.density for m in materials], np.float64)[:, None]
    A = np.pi * r**2
    Iarea = np.pi * r**4 / 4.0
    mass_seg = rho * A * seg  # [G, S]
    mass = np.zeros((G, N))
    mass[:, :-1] += 0.5 * mass_seg
    mass[:, 1:] += 0.5 * mass_seg
    stretch = np.zeros((G, N, 3))
    stretch[:, :S, 0] = 1.0 / (SHEAR_COEFFICIENT * Gm * A * seg)
    stretch[:, :S, 1] = stretch[:, :S, 0]
    stretch[:, :S, 2] = 1.0 / (E * A * seg)
    bend = np.zeros((G, N, 3))
    if S >= 2:
        lbar = np.asarray(joint_length, np.float64)
        bend[:, : S - 1, 0] = 1.0 / (E * Iarea * lbar)
        bend[:, : S - 1, 1] = bend[:, : S - 1, 0]
        bend[:, : S - 1, 2] = 1.0 / (Gm * 2.0 * Iarea * lbar)
    inertia = np.ones((G, N, 3))
    inertia[:, :S, 0] = mass_seg * (r**2 / 4.0 + seg**2 / 12.0)
    inertia[:, :S, 1] = inertia[:, :S, 0]
    inertia[:, :S, 2] = mass_seg * r**2 / 2.0
    inv_inertia = 1.0 / inertia
    inv_inertia[:, S:] = 0.0
    damping = np.array([[m.stretch_damping, m.bend_damping] for m in materials], np.float64)
    return RodProperties(1.0 / mass, stretch, bend, inv_inertia, damping)
