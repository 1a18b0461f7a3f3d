"""The learned dynamics models behind the `DynamicsModel` interface (paper: "Hair Combing Dynamics Modeling"):
key tool poses -> the network's `predict_next` under `torch.no_grad()` (`hairbot.dynamics.network`; the
volumetric ones: motion map on the model's device (`motion_map_from_poses`) -> ControlNet, V-FiLM, V-1layer or
V-UNet -> thresholded occupancy; PC-GNN: points of the state -> graph rollout -> voxelized points) ->
`HairState` on the model's grid.

On the CPU a prediction runs with the network's weights in the channels-last 3D layout (oneDNN's fast path
for the few channels of these volumes: the decoder about twice as fast); they go back to the default layout
afterwards, since oneDNN's CPU backward of channels-last 3D convolutions crashes (training stays as it was).

Memory: the dense motion map is [B, X, Y, Z, K, 2] float32, 64 MiB per motion on the paper's grid with K = 16;
`max_batch` bounds how many motions run at once (the planner's batches are split into chunks of it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from hairbot.dynamics.network import DynamicsNetwork
from hairbot.dynamics.presets import ModelConfig, model_preset
from hairbot.dynamics.protocol import DynamicsModel, Motions
from hairbot.dynamics.weights import build_model, load_model, save_model
from hairbot.errors import ConfigError
from hairbot.state.grid import HairState


class LearnedDynamics(DynamicsModel):
    """A trained `DynamicsNetwork` (ControlNet model, V-FiLM, V-1layer, V-UNet or PC-GNN) as a `DynamicsModel`."""

    def __init__(self, model: DynamicsNetwork, threshold: float = 0.5, max_batch: int = 16):
        if not isinstance(model, DynamicsNetwork):
            raise ConfigError(f"LearnedDynamics: expected a DynamicsNetwork, got {type(model).__name__}")
        if not (0.0 < threshold < 1.0) or max_batch < 1:
            raise ConfigError(
                f"LearnedDynamics: expected threshold in (0, 1) and max_batch >= 1, got {threshold}, {max_batch}"
            )
        self.model = model
        self.threshold = float(threshold)
        """Occupancy probability above which a voxel is predicted occupied."""
        self.max_batch = int(max_batch)
        """Motions run through the network at once."""
        self.grid = model.config.grid
        self.motion = model.config.motion
        self.name = model.display_name

    @classmethod
    def from_config(cls, config: ModelConfig | str, **kwargs) -> LearnedDynamics:
        """An untrained model of a config or preset name (`hairbot.dynamics.presets`; tests, training from
        scratch)."""
        if isinstance(config, str):
            config = model_preset(config)
        return cls(build_model(config).freeze_pretrained().eval(), **kwargs)

    @classmethod
    def load(cls, name_or_path: str | Path, device: str | torch.device = "cpu", **kwargs) -> LearnedDynamics:
        """A saved model (`hairbot.dynamics.weights`): a folder path, a `hairbot train` run folder or a shipped name
        ("cpu-small"); any architecture (`hairbot.dynamics.presets.ARCHITECTURES`)."""
        return cls(load_model(name_or_path, device), **kwargs)

    def save(self, folder: str | Path) -> Path:
        """Write the model's `model.safetensors` and `config.json` into `folder`."""
        return save_model(self.model, folder)

    @property
    def config(self) -> ModelConfig:
        """The network's config."""
        return self.model.config

    @property
    def device(self) -> torch.device:
        return next(self.model.parameters()).device

    def _predict(self, states: HairState, motions: Motions, strands: np.ndarray | None) -> HairState:
        was_training = self.model.training
        self.model.eval()
        fast = self.device.type == "cpu"
        if fast:
            self.model.to(memory_format=torch.channels_last_3d)
        try:
            with torch.no_grad():
                chunks = []
                for lo in range(0, motions.batch, self.max_batch):
                    part = slice(lo, lo + self.max_batch)
                    chunks.append(
                        self.model.predict_next(states[part], motions.tips[part], motions.axes[part], self.threshold)
                    )
        finally:
            if fast:
                self.model.to(memory_format=torch.contiguous_format)
            self.model.train(was_training)
        if len(chunks) == 1:
            return chunks[0]
        return HairState(
            occupancy=torch.cat([c.occupancy for c in chunks]),
            orientation=torch.cat([c.orientation for c in chunks]),
            grid=self.grid,
        )
