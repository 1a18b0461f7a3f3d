"""The baselines trained end to end from scratch as `Task`s (paper: appendix "Method Implementation": "We do not
use pre-training for V-UNet", "... for PC-GNN"), on `hairbot.data.TransitionDataset` transitions.

    VUNetTask      (x [B, 4, X, Y, Z], motion map [B, X, Y, Z, K, 2]) -> x'     `hair_losses` (as ours)
    PointGNNTask   (points of x [B, P, 3] x2, key poses [B, K, 3] x2) -> points of x'   Chamfer + cosine

Every parameter trains. PointGNNTask's collate samples each state's points from its occupied voxel centres with
the global CPU generator, which the loop seeds and checkpoints (so a resumed run draws the same points; with
`num_workers` > 0 the workers draw them, reproducible for one uninterrupted run). At the end of the run the loop
writes the model to RUN_DIR/model (`export`), which `LearnedDynamics.load` reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from hairbot.dynamics.baseline_config import PointGNNConfig, VUNetConfig
from hairbot.dynamics.losses import LossConfig
from hairbot.dynamics.point_losses import PointLossConfig
from hairbot.dynamics.training.hair_tasks import collate_transitions


class _ExportTask:
    """`export(folder)`: the trained model as `hairbot.dynamics.weights` files."""

    model: torch.nn.Module

    def export(self, folder: Path) -> Path:
        from hairbot.dynamics.weights import save_model

        return save_model(self.model, folder)


class VUNetTask(_ExportTask):
    """V-UNet, every weight trained, on (state, motion map) -> next state."""

    name = "v-unet"

    def __init__(self, config: VUNetConfig, loss: LossConfig = LossConfig()):
        from hairbot.dynamics.vunet import VUNetDynamics

        self.config, self.loss_config = config.validate(), loss.validate()
        self.model = VUNetDynamics(config)

    def collate(self, items: Sequence[dict]) -> dict:
        return collate_transitions(items)

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        _, losses = self.model(batch["x"], batch["motion"], batch["target"], self.loss_config)
        return losses


class PointGNNTask(_ExportTask):
    """PC-GNN, every weight trained, on (state points, key poses) -> next-state points."""

    name = "pc-gnn"

    def __init__(self, config: PointGNNConfig, loss: PointLossConfig = PointLossConfig()):
        from hairbot.dynamics.pcgnn import PointGNNDynamics

        self.config, self.loss_config = config.validate(), loss.validate()
        self.model = PointGNNDynamics(config)

    def collate(self, items: Sequence[dict]) -> dict:
        from hairbot.dynamics.pcgnn import state_points

        cfg = self.config

        def points(prefix: str) -> tuple[torch.Tensor, torch.Tensor]:
            occ = torch.stack([torch.as_tensor(it[f"{prefix}occupancy"]) for it in items]).bool()
            ori = torch.stack([torch.as_tensor(it[f"{prefix}orientation"]) for it in items]).float()
            xyz, dirs, _ = state_points(occ, ori, cfg.grid, cfg.points)
            return xyz, dirs

        xyz, dirs = points("")
        next_xyz, next_dirs = points("next_")
        return {
            "xyz": xyz,  # [B, P, 3] m
            "dirs": dirs,
            "next_xyz": next_xyz,
            "next_dirs": next_dirs,
            "tips": torch.stack([torch.as_tensor(it["key_tips"]) for it in items]).float(),  # [B, K, 3] m
            "axes": torch.stack([torch.as_tensor(it["key_axes"]) for it in items]).float(),
        }

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        target = (batch["next_xyz"], batch["next_dirs"])
        _, losses = self.model(batch["xyz"], batch["dirs"], batch["tips"], batch["axes"], target, self.loss_config)
        return losses
