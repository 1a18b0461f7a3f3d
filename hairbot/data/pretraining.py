"""States for the state autoencoder's pre-training beyond the recorded ones (paper: "State Latent Space
Pre-training", which pre-trains on combing states plus deformed variants and a database of neat hairstyles).

`PretrainStates` is a torch Dataset of volumetric states of procedural variations of the *training* styles (new
seeds, and every continuous style parameter jittered around the preset), neat or lightly deformed. Item i is a
function of (config seed, i) only, so it needs no storage and every worker and rank agrees on it. The unseen
styles never appear. Items have the keys of `StateDataset` items (occupancy, orientation, index, style), so the
two concatenate for phase 1.

A light deformation is kinematic, not simulated: a smooth random displacement field (a few Gaussian bumps,
growing from zero at the root along each strand) followed by a follow-the-leader pass that keeps every segment's
rest length and keeps vertices outside the head. Lengths in m.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from hairbot.errors import require
from hairbot.hair.procedural import generate_hairstyle
from hairbot.hair.styles import TRAIN_STYLES, UNSEEN_STYLES, style_config
from hairbot.head import HeadModel, default_head
from hairbot.sim.config import PRESET_SIZES
from hairbot.state.grid import GridConfig
from hairbot.state.voxelize import voxelize_strands

JITTERED = ("length", "length_variation", "droop", "lift", "volume", "noise", "comb_strength", "layering")
"""The continuous `HairstyleConfig` fields a variation scales by 1 + jitter * U(-1, 1) (then clipped to the
field's valid range)."""
_RANGES = {"length_variation": (0.0, 0.5), "layering": (0.0, 0.9), "noise": (0.0, 1.0), "droop": (0.0, 10.0)}
"""Valid ranges of the jittered fields that `HairstyleConfig.validate` bounds tightly."""


@dataclass(kw_only=True, frozen=True)
class PretrainStatesConfig:
    """How many variations, of which styles, at which size, and how they are deformed."""

    count: int = 1000
    """States in the dataset."""
    styles: tuple[str, ...] = TRAIN_STYLES
    """Styles the variations are drawn from (training styles only)."""
    num_strands: int = PRESET_SIZES["cpu-small"][0]
    """Strands per hairstyle."""
    num_vertices: int = PRESET_SIZES["cpu-small"][1]
    """Vertices per strand."""
    jitter: float = 0.15
    """Relative spread of the jittered style parameters (`JITTERED`)."""
    deformed_fraction: float = 0.5
    """Share of the states that are lightly deformed (the rest are neat)."""
    deform_amplitude_m: float = 0.02
    """Peak displacement of a deformation bump, m."""
    deform_bumps: int = 4
    """Gaussian bumps per deformation."""
    deform_width_m: float = 0.05
    """Standard deviation of a bump, m."""
    grid: GridConfig = GridConfig()
    """The grid the states are voxelized on."""
    seed: int = 0
    """Item i draws from numpy's generator seeded with (seed, i)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        need = functools.partial(require, self)
        need(self.count >= 1, "count", ">= 1")
        need(len(self.styles) > 0, "styles", "at least one style")
        unseen = sorted(set(self.styles) & set(UNSEEN_STYLES))
        need(not unseen, "styles", f"training styles only (not the unseen {unseen})")
        unknown = sorted(set(self.styles) - set(TRAIN_STYLES))
        need(not unknown, "styles", f"names from {list(TRAIN_STYLES)} (unknown: {unknown})")
        need(self.num_strands >= 1, "num_strands", ">= 1")
        need(self.num_vertices >= 4, "num_vertices", ">= 4")
        need(0.0 <= self.jitter < 1.0, "jitter", "in [0, 1)")
        need(0.0 <= self.deformed_fraction <= 1.0, "deformed_fraction", "in [0, 1]")
        need(0.0 <= self.deform_amplitude_m <= 0.1, "deform_amplitude_m", "in [0, 0.1] m")
        need(self.deform_bumps >= 1, "deform_bumps", ">= 1")
        need(0.005 <= self.deform_width_m <= 0.3, "deform_width_m", "in [0.005, 0.3] m")
        need(self.seed >= 0, "seed", ">= 0")


def style_variation(name: str, rng: np.random.Generator, jitter: float, num_strands: int, num_vertices: int):
    """A `HairstyleConfig` near preset `name`: a new seed and each `JITTERED` field scaled by 1 + jitter *
    U(-1, 1), clipped to its valid range."""
    base = style_config(name, num_strands=num_strands, num_vertices=num_vertices)
    changes = {"seed": int(rng.integers(0, 2**62))}
    for field in JITTERED:
        value = getattr(base, field) * (1.0 + jitter * rng.uniform(-1.0, 1.0))
        lo, hi = _RANGES.get(field, (0.0, math.inf))
        changes[field] = float(np.clip(value, lo, hi))
    cfg = dataclasses.replace(base, **changes)
    if cfg.curl_radius > 0.0:
        cfg = dataclasses.replace(cfg, curl_pitch=max(cfg.curl_pitch, cfg.finest_curl_pitch()))
    cfg.validate()
    return cfg


def deform_strands(
    positions: np.ndarray,
    rng: np.random.Generator,
    *,
    amplitude_m: float = 0.02,
    bumps: int = 4,
    width_m: float = 0.05,
    head: HeadModel | None = None,
    clearance_m: float = 0.001,
) -> np.ndarray:
    """Strands [S, N, 3] m bent by a smooth random displacement field, with every segment's length, the roots and
    vertex 1 (the root's direction) kept and every other vertex at least `clearance_m` outside the head."""
    head = head or default_head()
    p = np.asarray(positions, dtype=np.float64)
    S, N, _ = p.shape
    seg = np.linalg.norm(np.diff(p, axis=1), axis=-1)  # [S, N-1]
    arc = np.concatenate([np.zeros((S, 1)), np.cumsum(seg, axis=1)], axis=1)  # [S, N]
    growth = np.clip(arc / np.maximum(arc[:, -1:], 1e-9), 0.0, 1.0) ** 2  # 0 at the root, 1 at the tip
    flat = p.reshape(-1, 3)
    centres = flat[rng.integers(0, len(flat), size=bumps)]  # [bumps, 3], on the hair
    directions = rng.normal(size=(bumps, 3))
    directions *= amplitude_m / np.linalg.norm(directions, axis=1, keepdims=True)
    d2 = ((p[:, :, None, :] - centres) ** 2).sum(-1)  # [S, N, bumps]
    field = np.einsum("snb,bc->snc", np.exp(-0.5 * d2 / width_m**2), directions)
    target = p + growth[..., None] * field
    out = p.copy()
    for i in range(2, N):
        out[:, i] = _place(out[:, i - 1], target[:, i], seg[:, i - 1], head, clearance_m)
    return out.astype(np.float32)


def _place(prev: np.ndarray, target: np.ndarray, length: np.ndarray, head: HeadModel, clearance: float) -> np.ndarray:
    """Vertices [S, 3] at `length` from `prev` toward `target`, pushed out of the head along its distance gradient
    where they would come closer than `clearance` (twice: the push and the length constraint alternate)."""
    x = target
    for _ in range(2):
        d = x - prev
        x = prev + d * (length / np.maximum(np.linalg.norm(d, axis=1), 1e-12))[:, None]
        sdf = head.sdf(x)
        close = sdf < clearance
        if close.any():
            x[close] += (clearance - sdf[close])[:, None] * head.sdf_gradient(x[close])
    d = x - prev
    return prev + d * (length / np.maximum(np.linalg.norm(d, axis=1), 1e-12))[:, None]


class PretrainStates(Dataset):
    """`config.count` states of style variations, neat or lightly deformed; item i is the same on every call."""

    def __init__(self, config: PretrainStatesConfig = PretrainStatesConfig()):
        self.config = config

    def __len__(self) -> int:
        return self.config.count

    def strands(self, i: int) -> tuple[np.ndarray, str, bool]:
        """Item i's strands [S, N, 3] m, its style and whether it was deformed."""
        if not 0 <= i < len(self):
            raise IndexError(f"pre-training state {i} out of range [0, {len(self)})")
        cfg = self.config
        rng = np.random.default_rng([cfg.seed, i])
        style = cfg.styles[int(rng.integers(len(cfg.styles)))]
        hair = generate_hairstyle(style_variation(style, rng, cfg.jitter, cfg.num_strands, cfg.num_vertices))
        deformed = bool(rng.random() < cfg.deformed_fraction)
        positions = hair.positions
        if deformed:
            positions = deform_strands(
                positions, rng, amplitude_m=cfg.deform_amplitude_m, bumps=cfg.deform_bumps, width_m=cfg.deform_width_m
            )
        return positions, style, deformed

    def __getitem__(self, i: int) -> dict:
        positions, style, _ = self.strands(i)
        state = voxelize_strands(positions, self.config.grid, seed=int(i))
        return {
            "occupancy": torch.from_numpy(state.occupancy),
            "orientation": torch.from_numpy(state.orientation),
            "index": i,
            "style": style,
        }
