"""Configs of the baselines trained from scratch (paper: appendix "Method Implementation", "V-UNet Baseline" and
"PC-GNN Baseline") and their named presets. The latent-editing models and baselines (ControlNet, V-FiLM,
V-1layer) are `hairbot.dynamics.config.DynamicsModelConfig`s.

- `VUNetConfig`: the V-UNet (same state and motion maps as ours; a 4-level UNet, 64 x 64 x 128 -> 4 x 4 x 8 at
  paper size, attention fusion of the motion at every down-sampling level but the first, state and motion skips).
- `PointGNNConfig`: PC-GNN (RoboCraft): 2,000 oriented points, the tool as 10 points, 10 neighbours, 10
  message-passing steps.

The paper gives those numbers; widths, the neighbour radius and the encoders' layouts are ours, per field.
Presets: "v-unet-paper", "v-unet-cpu-small", "v-unet-tiny", "pc-gnn-paper", "pc-gnn-cpu-small", "pc-gnn-tiny"
(`BASELINE_PRESETS`); the same JSON round trip and one-line errors as `DynamicsModelConfig`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from hairbot.dynamics.config import CPU_SMALL_GRID, TINY_GRID, _from_json, _to_json
from hairbot.errors import ConfigError, require
from hairbot.state.grid import GridConfig
from hairbot.state.motion import MotionConfig


class _JsonConfig:
    """`replace`, `to_json` and `from_json` of a frozen config dataclass with a `validate()`."""

    def replace(self, **changes: Any):
        """A validated copy with top-level fields replaced."""
        return dataclasses.replace(self, **changes).validate()

    def to_json(self) -> dict:
        """Every field as plain JSON values (nested dicts, lists for tuples)."""
        return _to_json(self)

    @classmethod
    def from_json(cls, data: dict):
        """Inverse of `to_json`; raises ConfigError naming any unknown or ill-typed key."""
        config = _from_json(cls, data, cls.__name__)
        try:
            return config.validate()
        except TypeError as exc:
            raise ConfigError(f"{cls.__name__}: a value has the wrong type ({exc})") from None


@dataclass(kw_only=True, frozen=True)
class VUNetConfig(_JsonConfig):
    """V-UNet: state and motion maps -> next state, no pre-training (`hairbot.dynamics.vunet`)."""

    grid: GridConfig = GridConfig()
    """V0, the state grid the model reads and writes."""
    motion: MotionConfig = MotionConfig()
    """K key poses and the contact radius of the motion map [X, Y, Z, K, 2] it reads."""
    stem_channels: int = 16
    """Width of both streams at V0 (state: a 3^3 convolution; motion: a 1^3 convolution of the 2K channels)."""
    channels: tuple[int, ...] = (64, 128, 256, 512)
    """Width of each down-sampling level (one halving each); len = levels (paper: 4, down to V0 / 16)."""
    first_fused_level: int = 1
    """0-based index of the first level whose state features attend to the motion features (paper: every level
    but the first, 1)."""
    fusion_heads: int = 8
    """Attention heads of the fusion (must divide the width of every fused level)."""
    fusion_window: int = 3
    """Neighbourhood edge of the fusion (odd), as `ControlNetConfig.fusion_window`."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))

    @property
    def levels(self) -> int:
        """Down-sampling levels."""
        return len(self.channels)

    @property
    def bottleneck_shape(self) -> tuple[int, int, int]:
        """Resolution of the deepest level, V0 / 2^levels."""
        return tuple(s >> self.levels for s in self.grid.shape)

    def validate(self) -> VUNetConfig:
        self.grid.validate()
        self.motion.validate()
        require(self, len(self.channels) >= 1 and min(self.channels) >= 1, "channels", "one width >= 1 per level")
        factor = 2**self.levels
        require(
            self,
            all(s % factor == 0 for s in self.grid.shape),
            "channels",
            f"at most as many levels as grid.shape {self.grid.shape} can halve (each axis divisible by 2^levels)",
        )
        require(self, self.stem_channels >= 1, "stem_channels", ">= 1")
        require(self, 0 <= self.first_fused_level <= self.levels, "first_fused_level", f"in [0, {self.levels}]")
        fused = self.channels[self.first_fused_level :]
        require(
            self,
            self.fusion_heads >= 1 and all(c % self.fusion_heads == 0 for c in fused),
            "fusion_heads",
            f"a divisor of every fused level's width {fused}",
        )
        require(self, self.fusion_window >= 1 and self.fusion_window % 2 == 1, "fusion_window", "an odd int >= 1")
        return self


@dataclass(kw_only=True, frozen=True)
class PointGNNConfig(_JsonConfig):
    """PC-GNN: a RoboCraft-style particle graph network on oriented points (`hairbot.dynamics.pcgnn`)."""

    grid: GridConfig = GridConfig()
    """The grid of the states it reads (voxel centres become its points) and predicts (its points voxelized)."""
    motion: MotionConfig = MotionConfig()
    """K key poses (the rollout takes K - 1 steps, one per key-pose interval) and the tool's length."""
    points: int = 2000
    """Hair points sampled from a state's occupied voxel centres (paper: 2,000)."""
    tool_points: int = 10
    """Points along the tool's centre line, tip to flange end (paper: 10)."""
    neighbours: int = 10
    """Senders per receiving hair point at most: its nearest points within `radius_m` (paper: 10)."""
    radius_m: float = 0.03
    """Neighbour radius, m (ours: about 6 paper voxels; RoboCraft's is a fraction of the object's size)."""
    propagation_steps: int = 10
    """Message-passing steps per rollout step (paper: 10)."""
    hidden: int = 128
    """Width of the node and edge encoders, the propagators and the predictor (ours; RoboCraft's is 200)."""

    def validate(self) -> PointGNNConfig:
        self.grid.validate()
        self.motion.validate()
        for name, least in (("points", 2), ("tool_points", 2), ("neighbours", 1), ("propagation_steps", 1)):
            value = getattr(self, name)
            require(self, isinstance(value, int) and value >= least, name, f"an int >= {least}")
        require(self, self.motion.num_poses >= 2, "motion", "num_poses >= 2 (one rollout step per interval)")
        require(self, isinstance(self.radius_m, (int, float)) and self.radius_m > 0, "radius_m", "a length > 0 m")
        require(self, isinstance(self.hidden, int) and self.hidden >= 1, "hidden", "an int >= 1")
        return self


def vunet_paper() -> VUNetConfig:
    """The paper's grid and motion maps; 4 levels 64 x 64 x 128 -> 4 x 4 x 8, widths 64 ... 512."""
    return VUNetConfig().validate()


def vunet_cpu_small() -> VUNetConfig:
    """The cpu-small grid (32 x 32 x 64) and contact radius; 4 levels down to 2 x 2 x 4, widths 16 ... 64."""
    return VUNetConfig(
        grid=CPU_SMALL_GRID,
        motion=MotionConfig(contact_radius_voxels=1.5),
        stem_channels=8,
        channels=(16, 32, 64, 64),
        fusion_heads=4,
    ).validate()


def vunet_tiny() -> VUNetConfig:
    """The tiny grid (8 x 8 x 16), K 4; 2 levels down to 2 x 2 x 4: unit tests."""
    return VUNetConfig(
        grid=TINY_GRID,
        motion=MotionConfig(num_poses=4, contact_radius_voxels=1.0),
        stem_channels=4,
        channels=(4, 8),
        fusion_heads=2,
    ).validate()


def pcgnn_paper() -> PointGNNConfig:
    """The paper's numbers: 2,000 points, 10 tool points, 10 neighbours, 10 steps; width 128."""
    return PointGNNConfig().validate()


def pcgnn_cpu_small() -> PointGNNConfig:
    """The cpu-small grid, the paper's point, neighbour and step counts; width 32."""
    return PointGNNConfig(grid=CPU_SMALL_GRID, motion=MotionConfig(contact_radius_voxels=1.5), hidden=32).validate()


def pcgnn_tiny() -> PointGNNConfig:
    """The tiny grid, K 4; 64 points, 4 tool points, 4 neighbours, 2 steps, width 8: unit tests."""
    return PointGNNConfig(
        grid=TINY_GRID,
        motion=MotionConfig(num_poses=4, contact_radius_voxels=1.0),
        points=64,
        tool_points=4,
        neighbours=4,
        radius_m=0.12,
        propagation_steps=2,
        hidden=8,
    ).validate()


BASELINE_PRESETS = {
    "v-unet-paper": vunet_paper,
    "v-unet-cpu-small": vunet_cpu_small,
    "v-unet-tiny": vunet_tiny,
    "pc-gnn-paper": pcgnn_paper,
    "pc-gnn-cpu-small": pcgnn_cpu_small,
    "pc-gnn-tiny": pcgnn_tiny,
}
"""Presets of the from-scratch baselines by name: functions returning a validated config."""
