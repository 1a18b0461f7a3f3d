"""What determines a combing dataset's content: `GenerateConfig` (with its nested simulator, sampler, filter
and grid configs), `FilterConfig`, and `preset_config` (a config from a simulator preset).

The manifest stores `GenerateConfig.to_dict()`; a resumed run must match it. Lengths in m, times in s,
forces in N.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from hairbot.data.strokes import StrokeSamplerConfig, ToolPath
from hairbot.errors import ConfigError, require
from hairbot.hair.styles import style_split
from hairbot.sim import SimConfig
from hairbot.sim.config import PRESET_SIZES
from hairbot.sim.settle import SETTLE_S
from hairbot.state.grid import GridConfig
from hairbot.state.points import VOXEL_POINTS


@dataclass(kw_only=True)
class FilterConfig:
    """Thresholds of the named filter criteria (`hairbot.data.filters`)."""

    max_stretch: float = 0.05
    """excessive_stretch: largest |segment length / rest length - 1| allowed in either state."""
    max_head_penetration_m: float = 0.003
    """head_penetration: deepest free vertex allowed inside the head, m."""
    min_contact_force_n: float = 1e-5
    """no_contact: the largest hair force on the comb over the sub-motion must reach this, N (the solver reports
    exactly 0 without contact; the force scales with the strand count, `SimConfig.force_linear_density`)."""
    max_force_n: float = 10.0
    """excessive_force: largest hair force on the comb allowed, N (the safety layer's max_hair_force_n)."""
    moved_m: float = 0.002
    """small_change: a strand moved when one of its vertices moved farther than this between the states, m."""
    min_moved_fraction: float = 0.005
    """small_change: at least max(1, ceil(this * strands)) strands must move."""
    far_m: float = 0.05
    """nonlocal_change: a strand is far from the motion when all its vertices are farther than this from the
    comb's path (its centre line from the stroke's start to the end of the sub-motion), m."""
    max_far_moved_fraction: float = 0.25
    """nonlocal_change: at most this fraction of all strands may start moving while far from the motion."""

    def validate(self) -> "FilterConfig":
        need = functools.partial(require, self)
        for name in ("max_stretch", "max_head_penetration_m", "min_contact_force_n", "max_force_n", "moved_m", "far_m"):
            value = getattr(self, name)
            need(math.isfinite(value) and value >= 0, name, "a finite number >= 0")
        for name in ("min_moved_fraction", "max_far_moved_fraction"):
            need(0.0 <= getattr(self, name) <= 1.0, name, "in [0, 1]")
        return self


@dataclass(kw_only=True)
class GenerateConfig:
    """Everything that determines a dataset's content (the manifest stores it; a resume must match it)."""

    styles: tuple[str, ...]
    """Hairstyle presets; each belongs to the split `hairbot.hair.styles.style_split` gives it."""
    motions: int
    """Strokes per style (each yields `segments` sub-motions)."""
    seed: int = 0
    """Root seed: strokes, point down-sampling and the hairstyles' growth all derive from it."""
    preset: str = "cpu-small"
    """Simulator preset the sizes and `sim` came from (a label; `sim`, `strands` and `vertices` rule)."""
    sim: SimConfig = field(default_factory=lambda: SimConfig.preset("cpu-small"))
    """Simulator parameters."""
    strands: int = PRESET_SIZES["cpu-small"][0]
    """Strands per hairstyle."""
    vertices: int = PRESET_SIZES["cpu-small"][1]
    """Vertices per strand."""
    worlds: int = 8
    """Hair worlds simulated together in one work unit (one batched solver)."""
    strokes_per_world: int = 2
    """Strokes each world combs in a row (a unit holds worlds x strokes_per_world strokes)."""
    segments: int = 4
    """Sub-motions per stroke, equal in time."""
    max_span: int = 4
    """Longest candidate transition, in consecutive segments (1: single segments only)."""
    settle_s: float = 0.3
    """Rest after each stroke, s, part of its last sub-motion."""
    settle_s_gravity: float = SETTLE_S
    """With gravity "always" (`sim.gravity_mode`): the longest each hairstyle settles under gravity, no comb,
    before its first stroke, simulated s (`hairbot.data.simulate.settled_hair`); every world starts from the
    settled hair. 0: from the procedural shape, which then sags everywhere during the first sub-motions.
    Scheduled gravity never settles: undisturbed strands rest in their procedural shape."""
    tool_path: ToolPath = "arm"
    """'arm': the hair follows the checked arm trajectory's tool poses; 'stroke': the sampled stroke's
    (`--kinematic-only`; both pass the same robot check)."""
    sampler: StrokeSamplerConfig = field(default_factory=StrokeSamplerConfig)
    """Stroke distributions."""
    filters: FilterConfig = field(default_factory=FilterConfig)
    """Filter thresholds."""
    grid: GridConfig = field(default_factory=GridConfig)
    """Voxel grid of the states."""
    voxel_points: int = VOXEL_POINTS
    """Oriented points each state is down-sampled to before voxelization (paper: 50K)."""
    key_poses: int = 16
    """Tool poses stored per transition, uniform in time (the paper's K)."""

    def validate(self) -> "GenerateConfig":
        need = functools.partial(require, self)
        need(
            len(self.styles) > 0 and len(set(self.styles)) == len(self.styles),
            "styles",
            "a non-empty tuple of distinct hairstyle names",
        )
        for s in self.styles:
            style_split(s)  # raises ConfigError listing the valid names
        need(self.motions >= 1, "motions", ">= 1")
        need(self.seed >= 0, "seed", ">= 0")
        need(self.strands >= 1, "strands", ">= 1")
        need(self.vertices >= 3, "vertices", ">= 3")
        need(self.worlds >= 1, "worlds", ">= 1")
        need(self.strokes_per_world >= 1, "strokes_per_world", ">= 1")
        need(self.segments >= 1, "segments", ">= 1")
        need(1 <= self.max_span <= self.segments, "max_span", f"in [1, segments = {self.segments}]")
        need(math.isfinite(self.settle_s) and self.settle_s >= 0, "settle_s", ">= 0 s")
        need(math.isfinite(self.settle_s_gravity) and self.settle_s_gravity >= 0, "settle_s_gravity", ">= 0 s")
        need(self.tool_path in ("arm", "stroke"), "tool_path", "'arm' or 'stroke'")
        need(self.voxel_points >= 1, "voxel_points", ">= 1")
        need(self.key_poses >= 2, "key_poses", ">= 2")
        self.sim.validate()
        self.sampler.validate()
        self.filters.validate()
        self.grid.validate()
        return self

    @property
    def settles(self) -> bool:
        """Whether each hairstyle is settled under gravity before its first stroke (gravity "always" and a
        settle time)."""
        return self.sim.gravity_mode == "always" and self.settle_s_gravity > 0.0

    @property
    def spans_per_stroke(self) -> int:
        """Candidate transitions per stroke: runs of 1..max_span of the `segments` segments."""
        return sum(self.segments - k + 1 for k in range(1, self.max_span + 1))

    @property
    def motions_per_unit(self) -> int:
        """Strokes per work unit: worlds x strokes_per_world."""
        return self.worlds * self.strokes_per_world

    def to_dict(self) -> dict:
        """JSON-ready nested dict (tuples become lists)."""
        return json_ready(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping) -> "GenerateConfig":
        """Inverse of `to_dict`; unknown keys raise ConfigError naming the valid ones."""
        values = dict(data)
        nested = {"sim": SimConfig, "sampler": StrokeSamplerConfig, "filters": FilterConfig, "grid": GridConfig}
        for key, kind in nested.items():
            if key in values and isinstance(values[key], Mapping):
                values[key] = _build(kind, values[key], f"GenerateConfig.{key}")
        return _build(cls, values, "GenerateConfig").validate()


def preset_config(preset: str, *, styles: tuple[str, ...], motions: int, **overrides) -> GenerateConfig:
    """A config for a simulator preset: its `SimConfig` and strand sizes (`PRESET_SIZES`); `overrides` set
    any other GenerateConfig field (nested configs as dicts merge into the preset's)."""
    if preset not in PRESET_SIZES:
        raise ConfigError(f"unknown preset {preset!r}; valid: {', '.join(PRESET_SIZES)}")
    strands, vertices = PRESET_SIZES[preset]
    base = GenerateConfig(
        styles=tuple(styles),
        motions=motions,
        preset=preset,
        sim=SimConfig.preset(preset),
        strands=strands,
        vertices=vertices,
        worlds=8 if preset == "cpu-small" else 32,
    )
    return GenerateConfig.from_dict(_merge(base.to_dict(), json_ready(dict(overrides))))


def json_ready(value):
    """Nested tuples -> lists, numpy scalars and arrays -> Python values (for JSON and zarr attributes)."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _merge(base: dict, overrides: Mapping) -> dict:
    """base with overrides applied, nested mappings merged key by key."""
    out = dict(base)
    for k, v in overrides.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def _build(kind, values: Mapping, where: str):
    """The dataclass `kind` from a mapping of its fields (lists -> tuples); unknown fields raise ConfigError."""
    names = {f.name: f for f in dataclasses.fields(kind)}
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ConfigError(f"{where}: unknown fields {unknown}; valid: {sorted(names)}")
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return kind(**converted)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None
