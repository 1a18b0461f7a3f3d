"""Simulator configuration and its named presets.

`SimConfig.preset("paper")` holds the paper's parameter table (appendix, "Key Simulation Parameters for Hair
Combing"); `"cpu-small"` is the same solver with fewer iterations, sized for tests and the README demo on
two CPU cores; `"physical"` swaps the paper's strands for Cosserat rods with SI material parameters and a
direct per-strand solve (`hairbot.sim.physical`, docs/physical.md). Frictions, the tool-contact and
gravity-scheduling details are not in the paper's table: the values here are ours and documented per field.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Literal

from hairbot.errors import ConfigError, require
from hairbot.stroke import TOOL_LENGTH_M, TOOL_RADIUS_M

GravityMode = Literal["scheduled", "always", "off"]
StrandModel = Literal["xpbd", "cosserat"]


@dataclass(kw_only=True, frozen=True)
class SimConfig:
    """Parameters of the XPBD strand solver."""

    dt: float = 0.01
    """Simulation step, s (one `HairSolver.step()`)."""
    substeps: int = 5
    """Substeps per step; constraints, contacts and the tool pose are all updated every substep."""
    gravity: tuple[float, float, float] = (0.0, 0.0, -5.0)
    """World-frame gravity, m/s^2 (the paper uses -5, not -9.81)."""
    damping: float = 0.99
    """Fraction of its velocity a particle keeps per substep (1.0 = undamped)."""
    particle_radius: float = 0.005
    """Collision radius of a strand particle, m (the paper's particle size 0.01 read as a diameter)."""
    linear_density: float = 1.0
    """Mass per metre of strand in the solver, kg/m (the paper's 1.0): a particle's mass is this times its
    share of rest length. Collisions are kinematic, so it only weighs compliance against inertia."""
    force_linear_density: float = 3.0e-3
    """Mass per metre of one simulated strand used to report hair-on-tool forces, kg/m (ours: a simulated
    strand stands for about 50 real hairs)."""
    stretch_iterations: int = 20
    """Gauss-Seidel iterations of the neighbour distance constraints per substep."""
    bending_iterations: int = 20
    """Gauss-Seidel iterations of the bending (consecutive-triplet angle) constraints per substep."""
    twist_iterations: int = 20
    """Gauss-Seidel iterations of the twist (skip-connected angle) constraints per substep."""
    stretch_compliance: float = 0.0
    """XPBD compliance (inverse stiffness, m/N) of the neighbour distance constraints; 0 = inextensible (the
    paper's; each substep ends with the follow-the-leader sweep). Above 0 the sweep is off, and the iterations
    alone do not hold the lengths where bending and twist constraints pull against them (strands stretch
    once the comb meets the hair)."""
    ftl_velocity_correction: float = 1.0
    """Scale s of the dynamic follow-the-leader velocity correction (Mueller et al. 2012, "Fast Simulation of
    Inextensible Hair and Fur"): with the sweep on, vertex i's velocity gains -s d_{i+1} / substep_dt, d_{i+1}
    the sweep's shift of the next vertex, m. The sweep moves only the child of each segment; without the
    correction (0) those one-sided shifts become velocity, and strands draped on the head never come to rest
    under gravity (tips keep swinging at ~0.1 m/s). In [0, 1]."""
    bending_compliance: float = 1e-5
    """XPBD compliance (inverse stiffness, rad/(N m)) of the consecutive-triplet angle constraints."""
    twist_compliance: float = 1e-5
    """XPBD compliance (inverse stiffness, rad/(N m)) of the skip-connected (i-k, i, i+k) angle constraints."""
    relaxation: float = 1.0
    """Scale of every constraint correction (1.0 = plain Gauss-Seidel)."""
    clamp_root: bool = True
    """Pin the first segment too, so the root's direction is held by the scalp like a follicle (ours; with
    only the root pinned a strand pivots freely about it and no bending stiffness can hold it up)."""
    twist_gap: int = 15
    """Default index gap k of the twist constraints, given for the paper's 100-vertex strands; hairstyles carry
    their own (10..30 in the paper)."""
    head_friction: float = 0.3
    """Coulomb coefficient between hair and head (ours)."""
    tool_friction: float = 0.2
    """Coulomb coefficient between hair and comb (ours)."""
    hair_friction: float = 0.1
    """Coulomb coefficient between strands (ours)."""
    tool_slip_stretch: float = 0.002
    """Relative segment length error at which a strand the comb holds against its root (or pinches against
    the scalp) slips past the comb instead of stretching (ours: the real comb has a compliant tip; hair is
    not torn by it)."""
    inter_strand_contacts: bool = True
    """Particle-particle contacts between strands through a grid of particles sorted by cell (sim/contacts.py)."""
    contact_spacing: float = 0.85
    """Largest rest arc between the particles of a strand that take part in inter-strand contacts, in contact
    distances 2 r (ours; `hairbot.sim.contacts.contact_strides`; 0: every particle). Each contact particle
    stands for the vertices around it. Two strands whose contact particles are s apart may meet between them
    as close as sqrt(1 - s^2 / 2) x 2 r. Particles wider than the vertex spacing overlap along a strand, and
    the contact work grows with the square of the particles in it."""
    tool_radius: float = TOOL_RADIUS_M
    """Radius of the comb's collision capsule, m."""
    tool_length: float = TOOL_LENGTH_M
    """Length of the comb capsule's core segment from its tip along its axis, m."""
    gravity_mode: GravityMode = "scheduled"
    """'scheduled': gravity acts on a strand once it was disturbed (the paper's scheduling); 'always'; 'off'."""
    gravity_threshold: float = 0.005
    """Displacement from rest, m, of any particle that marks its strand disturbed (turns its gravity on). The
    paper gives no value; ours is the paper's particle radius. Below it, the nudges a strand gets from its
    disturbed neighbours turn its gravity on, it sags from its (non-equilibrium) rest shape and nudges the
    next ones, cascading over the head."""
    rest_speed: float = 0.001
    """Particles of strands without gravity that end a substep slower than this, m/s, stop (ours: the static
    friction of real hair). Without it, the tiny pushes a disturbed strand gives its many neighbours decay
    only with the damping and ripple on through the contacts over the whole head; 0 turns it off."""
    roots_slip_under_comb: bool = True
    """The comb passes over the part of each strand within `tool_radius + 2 * particle_radius` of its clamped
    root (rest arc; ours), or within half its free length where that is shorter (a short strand keeps its
    outer half combable). The comb's tip runs a few millimetres above the scalp, where the root vertices sit:
    no position of those vertices clears the tip, the scalp and the stiff angle constraints at once, and the
    solve answers that conflict by jumping the whole strand in a substep, flinging it. Real root hair slips
    under and between a comb's teeth (the paper: fine strands slip through gaps between tool and head). The
    least reach that makes the conflict solvable is `tool_radius + particle_radius`; one more particle radius
    leaves the solve room."""
    max_speed: float = 1.0
    """Fastest a particle may leave a substep relative to the head, m/s (ours; 0: no bound): a bound on what
    a conflict the solve cannot resolve turns into velocity, such as a strand pinched between the comb's tip
    and the scalp. Real hair's air drag and soft bending keep a release slow; the bound sits well above the
    comb's speed near the head."""
    sleep_at_rest: bool = True
    """A strand whose particles all stopped (see `rest_speed`; never with gravity on) skips the solve until
    something can touch it: the comb within reach, a contact from a moving strand, its gravity turning on or
    the head moving (ours, the deactivation of rigid-body engines). What it gives up is the drift below
    `rest_speed` a resting strand's solve still makes; what it saves is the solve of most of the hair, which
    rests while the comb works one region."""
    check_every: int = 10
    """Steps between checks for non-finite positions (each check synchronises with the device)."""
    head_contacts: bool = True
    """Collide hair with the head (False: the head is not there for the hair; roots still follow its pose)."""
    strand_model: StrandModel = "xpbd"
    """'xpbd': the paper's position-based strands (compliances above, Gauss-Seidel iterations); 'cosserat':
    Cosserat rods with a material frame per segment, stiffness, mass and damping from each strand's
    `Material` (SI units), solved directly per strand (`hairbot.sim.physical`). With 'cosserat' the
    compliances, iterations, relaxation of the angle and stretch constraints, `linear_density`,
    `force_linear_density`, the follow-the-leader sweep, the comb-segment test and sleeping are unused."""
    direct_iterations: int = 4
    """'cosserat': most Newton iterations of the direct per-strand solve per substep (each one block-
    tridiagonal factorisation); the solve stops earlier once `direct_tolerance` is met."""
    direct_tolerance: float = 1e-5
    """'cosserat': the solve of a strand stops once every constraint residual |C + alpha~ lambda| is below
    this: strain for stretch-shear, rad (Darboux vector residual x joint length) for bend-twist (float32
    rounding leaves about 1e-6)."""

    def validate(self) -> "SimConfig":
        """Check every field's range; raises ConfigError naming the field, what it expects and what it got."""

        need = functools.partial(require, self)

        need(self.dt > 0, "dt", "> 0")
        need(self.substeps >= 1, "substeps", ">= 1")
        need(len(self.gravity) == 3, "gravity", "3 components")
        need(0.0 < self.damping <= 1.0, "damping", "in (0, 1]")
        need(self.particle_radius > 0, "particle_radius", "> 0")
        need(self.linear_density > 0, "linear_density", "> 0")
        need(self.force_linear_density > 0, "force_linear_density", "> 0")
        for f in ("stretch_iterations", "bending_iterations", "twist_iterations"):
            need(getattr(self, f) >= 0, f, ">= 0")
        for f in ("stretch_compliance", "bending_compliance", "twist_compliance"):
            need(getattr(self, f) >= 0, f, ">= 0")
        need(0.0 < self.relaxation <= 2.0, "relaxation", "in (0, 2]")
        need(0.0 <= self.ftl_velocity_correction <= 1.0, "ftl_velocity_correction", "in [0, 1]")
        need(self.twist_gap >= 2, "twist_gap", ">= 2")
        need(self.rest_speed >= 0, "rest_speed", ">= 0")
        need(self.max_speed == 0 or self.max_speed > self.rest_speed, "max_speed", "0 or above rest_speed")
        need(self.contact_spacing >= 0, "contact_spacing", ">= 0")
        for f in ("head_friction", "tool_friction", "hair_friction"):
            need(getattr(self, f) >= 0, f, ">= 0")
        need(self.tool_radius > 0 and self.tool_length > 0, "tool_radius", "tool radius and length > 0")
        need(self.gravity_mode in ("scheduled", "always", "off"), "gravity_mode", "'scheduled', 'always' or 'off'")
        need(self.gravity_threshold > 0, "gravity_threshold", "> 0")
        need(self.tool_slip_stretch > 0, "tool_slip_stretch", "> 0")
        need(self.check_every >= 1, "check_every", ">= 1")
        need(self.head_contacts in (True, False), "head_contacts", "True or False")
        need(self.strand_model in ("xpbd", "cosserat"), "strand_model", "'xpbd' or 'cosserat'")
        need(self.direct_iterations >= 1, "direct_iterations", ">= 1")
        need(self.direct_tolerance > 0, "direct_tolerance", "> 0")
        if self.strand_model == "cosserat":
            need(self.max_speed == 0, "max_speed", "0 with strand_model 'cosserat' (no speed cap)")
        return self

    @property
    def pinned_vertices(self) -> int:
        """Root vertices that move with the head, not with the solver (two with `clamp_root`: the root's
        direction is held too)."""
        return 2 if self.clamp_root else 1

    @property
    def substep_dt(self) -> float:
        """Duration of one substep, s."""
        return self.dt / self.substeps

    @property
    def max_iterations(self) -> int:
        """The most iterations of any constraint kind per substep."""
        return max(self.stretch_iterations, self.bending_iterations, self.twist_iterations)

    def replace(self, **changes) -> "SimConfig":
        """A copy with `changes` applied, validated."""
        return dataclasses.replace(self, **changes).validate()

    @staticmethod
    def preset(name: str) -> "SimConfig":
        """A named preset: see `PRESETS`."""
        try:
            return PRESETS[name]()
        except KeyError:
            raise ConfigError(f"unknown simulator preset {name!r}; valid: {', '.join(PRESETS)}") from None


def paper() -> SimConfig:
    """The paper's table: dt 0.01, 5 substeps, gravity -5, damping 0.99, 20/20/20 iterations, compliances
    0 / 1e-5 / 1e-5, relaxation 1, particle size 0.01."""
    return SimConfig().validate()


def cpu_small() -> SimConfig:
    """Paper physics with fewer iterations and a smaller particle, sized for `PRESET_SIZES["cpu-small"]` hair on
    a CPU."""
    return SimConfig(stretch_iterations=8, bending_iterations=4, twist_iterations=4, particle_radius=0.002).validate()


def physical() -> SimConfig:
    """Cosserat strands with material parameters in SI units, solved directly per strand: the paper's dt
    0.01 with 5 substeps, gravity -9.81, no velocity decay (damping is the material's, per strain rate),
    gravity always on, no speed cap, no sleeping, the paper's particle size and contacts. Sized for the
    paper's hair (`PRESET_SIZES`)."""
    return SimConfig(
        strand_model="cosserat",
        gravity=(0.0, 0.0, -9.81),
        damping=1.0,
        gravity_mode="always",
        max_speed=0.0,
        rest_speed=0.0,
        sleep_at_rest=False,
    ).validate()


PRESETS = {"paper": paper, "cpu-small": cpu_small, "physical": physical}
"""Simulator presets by name: functions returning a validated `SimConfig`."""

PRESET_SIZES = {"cpu-small": (200, 32), "paper": (2000, 100), "physical": (2000, 100)}
"""(strands, vertices per strand) of the hair each simulator preset is sized for."""
