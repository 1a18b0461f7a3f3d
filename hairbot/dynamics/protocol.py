"""The interface every dynamics model implements, learned or not: `predict(states, motions) -> next states`.

Paper: "Hair Combing Dynamics Modeling". A model maps a batch of volumetric hair states (`hairbot.state.HairState`
on the model's `grid`) and one combing motion per state to the predicted states after the motions. A motion is
K key tool poses in the head frame (`Motions`: tips [B, K, 3] m, unit axes [B, K, 3] from the tip toward the
flange); strokes are turned into key poses with `Motions.from_strokes`. The planner only sees this interface,
so the learned model, the identity model and the simulator are interchangeable.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from hairbot.errors import ConfigError
from hairbot.state.grid import GridConfig, HairState
from hairbot.state.motion import MotionConfig, key_poses
from hairbot.stroke import Stroke


@dataclass(frozen=True, eq=False)
class Motions:
    """Key tool poses of B motions, head frame: tips [B, K, 3] m, axes [B, K, 3] unit (tip -> flange)."""

    tips: torch.Tensor
    axes: torch.Tensor

    def __post_init__(self) -> None:
        if self.tips.dim() != 3 or self.tips.shape[-1] != 3 or self.axes.shape != self.tips.shape:
            raise ConfigError(
                f"Motions: expected tips and axes [B, K, 3], got {tuple(self.tips.shape)} and {tuple(self.axes.shape)}"
            )
        if not (torch.isfinite(self.tips).all() and torch.isfinite(self.axes).all()):
            raise ConfigError("Motions: tips and axes must be finite")

    @property
    def batch(self) -> int:
        return int(self.tips.shape[0])

    @property
    def num_poses(self) -> int:
        return int(self.tips.shape[1])

    def to(self, device: str | torch.device) -> Motions:
        """The same poses on another torch device (float32)."""
        return Motions(tips=self.tips.to(device, torch.float32), axes=self.axes.to(device, torch.float32))

    @classmethod
    def from_strokes(cls, strokes: Sequence[Stroke], num_poses: int, device: str | torch.device = "cpu") -> Motions:
        """K key poses uniform in time along each stroke (`hairbot.state.key_poses`)."""
        strokes = list(strokes)
        if not strokes:
            raise ConfigError("Motions.from_strokes: expected at least one stroke, got none")
        poses = [key_poses(s, num_poses) for s in strokes]
        tips = torch.tensor(np.stack([p[0] for p in poses]), dtype=torch.float32, device=device)
        axes = torch.tensor(np.stack([p[1] for p in poses]), dtype=torch.float32, device=device)
        return cls(tips=tips, axes=axes)

    @classmethod
    def coerce(cls, motions: object, num_poses: int, device: str | torch.device = "cpu") -> Motions:
        """`Motions` from Motions, one Stroke or a sequence of Strokes, or a (tips, axes) pair of arrays."""
        if isinstance(motions, Motions):
            return motions.to(device)
        if isinstance(motions, Stroke):
            return cls.from_strokes([motions], num_poses, device)
        if isinstance(motions, (list, tuple)) and motions and all(isinstance(m, Stroke) for m in motions):
            return cls.from_strokes(motions, num_poses, device)
        if isinstance(motions, (list, tuple)) and len(motions) == 2:
            tips, axes = (torch.as_tensor(np.asarray(a) if not torch.is_tensor(a) else a) for a in motions)
            return cls(tips=tips.to(device, torch.float32), axes=axes.to(device, torch.float32))
        raise ConfigError(
            f"motions: expected Motions, a Stroke, a sequence of Strokes or (tips [B, K, 3], axes [B, K, 3]), "
            f"got {type(motions).__name__}"
        )


class DynamicsModel(abc.ABC):
    """Predicts the hair state after a combing motion. Subclasses set `name`, `grid`, `motion` and implement
    `_predict`; `predict` checks and converts the inputs once for all of them."""

    name: str = "dynamics"
    """Short name used in tables and file names."""
    grid: GridConfig = GridConfig()
    """The grid the model's states live on."""
    motion: MotionConfig = MotionConfig()
    """How many key poses a motion has and how they become a motion map."""
    needs_strands: bool = False
    """True for models that simulate the strands themselves (they take `strands` in `predict`)."""

    def predict(self, states: HairState, motions: object, *, strands: np.ndarray | None = None) -> HairState:
        """Next states [B] for states [B] (batched `HairState` on `grid`) and B motions (see `Motions.coerce`).

        strands: [B, S, N, 3] m, head frame, the strands behind each state; required when `needs_strands`."""
        states = self.check_states(states)
        batch = states.batch_shape[0]
        motions = Motions.coerce(motions, self.motion.num_poses, self.device)
        if motions.batch != batch:
            raise ConfigError(f"{self.name}.predict: {batch} states but {motions.batch} motions")
        if self.needs_strands and strands is None:
            raise ConfigError(f"{self.name}.predict: this model simulates the strands; pass strands=[B, S, N, 3]")
        return self._predict(states, motions, strands)

    @abc.abstractmethod
    def _predict(self, states: HairState, motions: Motions, strands: np.ndarray | None) -> HairState:
        """Next states for checked inputs: states [B] on `grid` (torch, on `device`), motions on `device`."""

    @property
    def device(self) -> torch.device:
        """The torch device the model computes on."""
        return torch.device("cpu")

    def check_states(self, states: HairState) -> HairState:
        """States as a batch [B] of torch tensors on `device`; raises ConfigError unless they are on `grid`."""
        if not isinstance(states, HairState):
            raise ConfigError(f"{self.name}.predict: expected a HairState, got {type(states).__name__}")
        if states.grid != self.grid:
            raise ConfigError(
                f"{self.name}.predict: the states' grid {states.grid.shape} at {states.grid.voxel_m} m differs "
                f"from the model's {self.grid.shape} at {self.grid.voxel_m} m"
            )
        if len(states.batch_shape) != 1:
            raise ConfigError(
                f"{self.name}.predict: expected a batch [B] of states, got batch shape {states.batch_shape}"
            )
        return states.to_torch(self.device)


class IdentityDynamics(DynamicsModel):
    """The next state is the current state: the floor every learned model must beat, and a test double."""

    name = "identity"

    def __init__(self, grid: GridConfig = GridConfig(), motion: MotionConfig = MotionConfig()):
        self.grid = grid
        self.motion = motion

    def _predict(self, states: HairState, motions: Motions, strands: np.ndarray | None) -> HairState:
        return states
