"""The two training phases of the learned dynamics as `Task`s (paper: "State Latent Space Pre-training",
"Dynamics Learning"; the loss: `hairbot.dynamics.losses.hair_losses`).

    PretrainTask   HairAutoencoder reconstructs states:           x [B, 4, X, Y, Z] -> x
    DynamicsTask   the motion path edits the frozen latents:      (x, motion map [B, X, Y, Z, K, 2]) -> x'

Items are those of `hairbot.data.StateDataset` (occupancy, orientation) and `TransitionDataset` (the same plus
next_occupancy, next_orientation and motion), on the model's grid. In phase 2 every autoencoder tensor is
frozen (requires_grad=False, codebooks fixed, kept in eval mode by `LatentEditor.train`); only the motion path
trains. It starts from a phase-1 run's newest checkpoint (`pretrained_autoencoder`), and at the end of the run
the loop writes the model to RUN_DIR/model (`DynamicsTask.export`), which `LearnedDynamics.load` reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from hairbot.dynamics.autoencoder import HairAutoencoder
from hairbot.dynamics.config import DynamicsModelConfig
from hairbot.dynamics.losses import LossConfig
from hairbot.dynamics.training.checkpoint import load_checkpoint
from hairbot.dynamics.training.errors import CheckpointError


def stack_states(items: Sequence[dict], prefix: str = "") -> torch.Tensor:
    """[B, 4, X, Y, Z] float32 network input (occupancy 0/1, orientation x, y, z) of the items' states."""
    occ = torch.stack([torch.as_tensor(it[f"{prefix}occupancy"]) for it in items]).float()  # [B, X, Y, Z]
    ori = torch.stack([torch.as_tensor(it[f"{prefix}orientation"]) for it in items]).float()  # [B, X, Y, Z, 3]
    return torch.cat([occ[:, None], ori.movedim(-1, 1)], dim=1)


def collate_transitions(items: Sequence[dict]) -> dict:
    """A batch of transitions: {"x", "target": [B, 4, X, Y, Z] states, "motion": [B, X, Y, Z, K, 2] maps}."""
    return {
        "x": stack_states(items),
        "target": stack_states(items, "next_"),
        "motion": torch.stack([torch.as_tensor(it["motion"]) for it in items]).float(),
    }


class PretrainTask:
    """Phase 1: the two-level VQ autoencoder reconstructs each state (EMA codebooks update in training)."""

    name = "pretrain"

    def __init__(self, config: DynamicsModelConfig, loss: LossConfig = LossConfig()):
        self.config, self.loss_config = config.validate(), loss.validate()
        self.model = HairAutoencoder(config.autoencoder)

    def collate(self, items: Sequence[dict]) -> dict:
        return {"x": stack_states(items)}

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        _, losses = self.model(batch["x"], self.loss_config)
        return losses


class DynamicsTask:
    """Phase 2: ControlNet (or V-FiLM, as `config.controlnet.conditioning` says) over a frozen autoencoder."""

    name = "dynamics"

    def __init__(
        self,
        config: DynamicsModelConfig,
        autoencoder_state: dict[str, torch.Tensor] | None,
        loss: LossConfig = LossConfig(),
    ):
        from hairbot.dynamics.weights import build_model

        self.config, self.loss_config = config.validate(), loss.validate()
        autoencoder = HairAutoencoder(config.autoencoder)
        if autoencoder_state is not None:
            autoencoder.load_state_dict(autoencoder_state, strict=True)
        self.model = build_model(config, autoencoder).freeze_pretrained()  # copies taken from the loaded weights

    def collate(self, items: Sequence[dict]) -> dict:
        return collate_transitions(items)

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        _, losses = self.model(batch["x"], batch["motion"], batch["target"], self.loss_config)
        return losses

    def export(self, folder: Path) -> Path:
        """The trained model as `hairbot.dynamics.weights` files: `LearnedDynamics.load(folder)` reads them."""
        from hairbot.dynamics.weights import save_model

        return save_model(self.model, folder)


def pretrained_autoencoder(run_dir: str | Path, config: DynamicsModelConfig) -> dict[str, torch.Tensor]:
    """The autoencoder weights (codebooks included) of a phase-1 run's newest checkpoint, checked to be of
    `config.autoencoder`'s architecture. Raises CheckpointError."""
    checkpoint = load_checkpoint(Path(run_dir))
    if checkpoint.meta.get("task") != PretrainTask.name:
        raise CheckpointError(f"{checkpoint.path}: a {checkpoint.meta.get('task')!r} run, not a pretrain run")
    state = checkpoint.model_state()
    expected = HairAutoencoder(config.autoencoder).state_dict()
    wrong = sorted(k for k in expected.keys() | state.keys() if k not in state or k not in expected)
    wrong += sorted(k for k in expected.keys() & state.keys() if expected[k].shape != state[k].shape)
    if wrong:
        raise CheckpointError(
            f"{checkpoint.path}: its autoencoder is not of this model config ({len(wrong)} tensors differ, "
            f"e.g. {wrong[0]}); pre-train with the same 'model' preset"
        )
    return state
