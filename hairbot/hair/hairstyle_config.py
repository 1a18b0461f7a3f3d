"""`HairstyleConfig`: every parameter that shapes one procedural hairstyle, with its checks, and the head-frame
landmarks the growth uses (whorls, ponytail tie, face guard). Lengths in metres, head frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from hairbot.errors import ConfigError
from hairbot.head import CRANIUM_CENTER, CRANIUM_RADII

SCALP_TOP_Z = float(CRANIUM_CENTER[2] + CRANIUM_RADII[2])
"""Height of the top of the cranium, m (root heights are measured from the hairline up to here)."""
CROWN_WHORL = np.array([0.0, -0.055, 0.105])
"""Where hair radiates from when there is no part line (the crown whorl), m."""
REAR_WHORL = np.array([0.0, -0.085, 0.085])
"""Whorl for hair combed forward: everything in front of it flows toward the face, m."""
PONYTAIL_TIE_Y = -0.121
"""y of the ponytail tie point, a few mm behind the back of the cranium, m (its height is configurable)."""
PONYTAIL_AXIS = np.array([0.0, -0.12, -1.0]) / np.linalg.norm([0.0, -0.12, -1.0])
"""Direction the ponytail hangs from the tie, slightly away from the neck."""
FACE_GUARD_Y = 0.03
FACE_GUARD_CENTER_XZ = np.array([0.0, -0.04])
FACE_GUARD_RADII_XZ = np.array([0.062, 0.076])
"""The face guard: the region y > FACE_GUARD_Y inside the superellipse |x/a|^4 + |(z-c)/b|^4 < 1 (brow line
z = 0.036 m to the chin, eyes at z ~ 0.01 m). No strand enters it, so no style covers the eyes, m."""
SEGMENTS_PER_CURL = 8
"""Least number of final segments per curl turn; fewer alias the helix into a zigzag."""


@dataclass(kw_only=True)
class HairstyleConfig:
    """Everything that shapes one procedural hairstyle. Lengths in metres, head frame."""

    name: str = "custom"
    """Style name, stored in `Strands.style`."""
    num_strands: int = 2000
    """Number of strands (paper scale 2000; the cpu-small simulator preset uses ~200)."""
    num_vertices: int = 100
    """Vertices per strand after resampling (paper scale 100; cpu-small ~32)."""
    length: float = 0.25
    """Mean length of a strand's centre line (before curl), m."""
    length_variation: float = 0.08
    """Relative standard deviation of strand length (clipped to +-2.5 sigma)."""
    comb: Literal["down", "back", "forward", "ponytail"] = "down"
    """Flow on the scalp: "down" falls away from the part line (from the crown whorl without one); "back"
    is swept back from the face; "forward" is combed toward the face from a rear whorl; "ponytail" gathers
    every strand at a tie on the back of the head and hangs it from there."""
    parting: Literal["none", "side", "middle"] = "none"
    """Part line for comb="down": none, side (at part_x) or middle (x = 0)."""
    part_x: float = 0.0
    """x of a side part, m: |part_x| in [0.01, 0.06]; must be 0 unless parting="side"."""
    comb_strength: float = 1.0
    """Weight of the comb direction against gravity near the scalp (0: only gravity and lift)."""
    lift: float = 0.02
    """Length scale over which a strand turns from its root direction toward its target, m (larger: more
    volume at the roots, spikier short hair)."""
    volume: float = 0.008
    """Extra stand-off of strands from the top of the head over those from the hairline, m."""
    standoff: float = 0.003
    """Minimum distance of every vertex (after the first few mm) from the skin, m."""
    fringe_length: float = 0.0
    """Length of the fringe (bangs) strands, m; 0 for none. Fringes end at the brow line at the latest."""
    fringe_coverage: float = 0.0
    """Share of the forehead width (0..1) whose front-hairline strands fall forward as fringe."""
    droop: float = 1.0
    """Strength of gravity in the target direction (0: none; about 1-3 for long hair)."""
    curl_radius: float = 0.0
    """Radius of the curl helix, m (0 for straight hair)."""
    curl_pitch: float = 0.03
    """Length of one curl turn along the centre line, m."""
    clumps: int = 0
    """Number of clumps (guide strands) the strands gather into; 0 for none."""
    clump_strength: float = 0.0
    """How far (0..1) a strand moves toward its guide at the tip (growing from 0 at the root)."""
    layering: float = 0.0
    """Layered cut, 0..0.9: strands rooted at the top of the head are this fraction shorter than at the
    hairline (length falls linearly with root height)."""
    cut_height: float | None = None
    """z of a cut plane below which strands end (at y = 0), m; None for no cut."""
    cut_slope: float = 0.0
    """dz/dy of the cut plane: negative makes the front longer (an A-line bob)."""
    asymmetry: float = 0.0
    """-0.9..0.9: strands on the +x side are up to this fraction longer and on the -x side shorter (the cut
    plane tilts the same way)."""
    ponytail_height: float = 0.045
    """z of the ponytail tie on the back of the head, m (comb="ponytail" only)."""
    noise: float = 0.15
    """Per-strand random wander of the target direction (0: perfectly combed)."""
    twist_gap: int = 20
    """Twist constraint index gap k of the simulator for this style (paper: 10..30)."""
    seed: int = 0
    """Seed of every random choice (roots, lengths, wander, curl phases)."""

    def summary(self) -> str:
        """The parameters that set this style apart, on one line."""
        flow = {
            "down": f"{self.parting} part" if self.parting != "none" else "from the crown",
            "back": "swept back",
            "forward": "combed forward",
            "ponytail": "ponytail",
        }[self.comb]
        parts = [f"length {self.length * 100:.0f} cm", flow, f"droop {self.droop:g}"]
        if self.fringe_length:
            parts.append(f"fringe {self.fringe_length * 100:.0f} cm x {self.fringe_coverage:.0%}")
        if self.curl_radius:
            parts.append(f"curl r {self.curl_radius * 1000:.0f} mm / pitch {self.curl_pitch * 100:.1f} cm")
        if self.clumps:
            parts.append(f"{self.clumps} clumps x {self.clump_strength:g}")
        if self.layering:
            parts.append(f"layering {self.layering:g}")
        if self.cut_height is not None:
            slope = f" slope {self.cut_slope:g}" if self.cut_slope else ""
            parts.append(f"cut at z {self.cut_height * 100:.1f} cm{slope}")
        if self.asymmetry:
            parts.append(f"asymmetry {self.asymmetry:+g}")
        parts.append(f"twist_gap {self.twist_gap}")
        return ", ".join(parts)

    def longest_strand(self) -> float:
        """Upper bound of a strand's centre-line length, m (length +2.5 sigma, on the long side of asymmetry)."""
        return self.length * (1.0 + 2.5 * self.length_variation) * (1.0 + abs(self.asymmetry))

    def finest_curl_pitch(self) -> float:
        """Finest curl pitch num_vertices can draw: SEGMENTS_PER_CURL segments per turn on the longest strand
        (a strand's N - 1 segments share its arc evenly, and every turn has the same arc), m."""
        return SEGMENTS_PER_CURL * self.longest_strand() / (self.num_vertices - 1)

    def validate(self) -> None:
        _check_int("num_strands", self.num_strands, 1, 200_000)
        _check_int("num_vertices", self.num_vertices, 2, 1000)
        _check_range("length", self.length, 0.01, 1.0)
        _check_range("length_variation", self.length_variation, 0.0, 0.4)
        _check_choice("comb", self.comb, ("down", "back", "forward", "ponytail"))
        _check_choice("parting", self.parting, ("none", "side", "middle"))
        if self.parting != "none" and self.comb != "down":
            raise ConfigError(
                f"parting must be 'none' unless comb is 'down', received parting={self.parting!r} "
                f"with comb={self.comb!r}"
            )
        if self.parting == "side":
            if not 0.01 <= abs(self.part_x) <= 0.06:
                raise ConfigError(f"a side part needs |part_x| in [0.01, 0.06] m, received {self.part_x!r}")
        elif self.part_x != 0.0:
            raise ConfigError(
                f"part_x must be 0 unless parting='side', received part_x={self.part_x!r} with parting={self.parting!r}"
            )
        _check_range("comb_strength", self.comb_strength, 0.0, 10.0)
        _check_range("lift", self.lift, 0.002, 0.2)
        _check_range("volume", self.volume, 0.0, 0.05)
        _check_range("standoff", self.standoff, 0.001, 0.02)
        _check_range("fringe_length", self.fringe_length, 0.0, 0.3)
        _check_range("fringe_coverage", self.fringe_coverage, 0.0, 1.0)
        if (self.fringe_length > 0.0) != (self.fringe_coverage > 0.0):
            raise ConfigError(
                f"fringe_length and fringe_coverage must both be 0 or both > 0, received "
                f"{self.fringe_length!r} and {self.fringe_coverage!r}"
            )
        _check_range("droop", self.droop, 0.0, 10.0)
        _check_range("curl_radius", self.curl_radius, 0.0, 0.05)
        _check_range("curl_pitch", self.curl_pitch, 0.005, 0.5)
        finest = self.finest_curl_pitch()
        if self.curl_radius > 0.0 and self.curl_pitch < finest:
            raise ConfigError(
                f"curl_pitch {self.curl_pitch:g} m is too fine for {self.num_vertices} vertices on strands up to "
                f"{self.longest_strand():.3g} m (each turn needs >= {SEGMENTS_PER_CURL} segments): expected "
                f"curl_pitch >= {finest:.4g} m or more vertices"
            )
        _check_int("clumps", self.clumps, 0, self.num_strands)
        _check_range("clump_strength", self.clump_strength, 0.0, 1.0)
        if (self.clumps > 0) != (self.clump_strength > 0.0):
            raise ConfigError(
                f"clumps and clump_strength must both be 0 or both > 0, received {self.clumps!r} "
                f"and {self.clump_strength!r}"
            )
        _check_range("layering", self.layering, 0.0, 0.9)
        if self.cut_height is not None:
            _check_range("cut_height", self.cut_height, -0.5, SCALP_TOP_Z)
        _check_range("cut_slope", self.cut_slope, -2.0, 2.0)
        _check_range("asymmetry", self.asymmetry, -0.9, 0.9)
        _check_range("ponytail_height", self.ponytail_height, -0.02, 0.08)
        _check_range("noise", self.noise, 0.0, 1.0)
        _check_int("twist_gap", self.twist_gap, 10, 30)
        _check_int("seed", self.seed, 0, 2**63 - 1)


def _check_range(name: str, value: object, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}], received {type(value).__name__} {value!r}")


def _check_int(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be an int in [{lo}, {hi}], received {type(value).__name__} {value!r}")


def _check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(map(repr, choices))}, received {value!r}")
