"""The toy task: a tiny 3D conv net fitting a fixed random teacher on synthetic volumes, in CPU seconds.

It exercises everything a real phase uses (a frozen part, dropout that draws from torch's RNG, several logged
losses, a held-out set) so the loop, checkpoints, DDP and the `hairbot train toy` command are tested without
the hair models.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.utils.data import Dataset

TOY_GRID = (4, 4, 8)
"""Voxels of a toy volume (X, Y, Z)."""
TOY_CHANNELS = 2
"""Channels of a toy volume, in and out."""


class ToyDataset(Dataset):
    """`size` volumes x [C, X, Y, Z] ~ N(0, 1) drawn from `seed`, and targets y = teacher(x), the teacher a
    fixed random conv net drawn from `teacher_seed` (a held-out set: another seed, the same teacher)."""

    def __init__(self, size: int = 64, seed: int = 0, teacher_seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.x = torch.randn(size, TOY_CHANNELS, *TOY_GRID, generator=g)  # [N, C, X, Y, Z]
        teacher = nn.Conv3d(TOY_CHANNELS, TOY_CHANNELS, 3, padding=1)
        g = torch.Generator().manual_seed(teacher_seed)
        with torch.no_grad():
            for p in teacher.parameters():
                p.copy_(torch.randn(p.shape, generator=g) * 0.3)
            self.y = torch.tanh(teacher(self.x))  # [N, C, X, Y, Z]

    def __len__(self) -> int:
        return len(self.x)

    def __getitem__(self, i: int) -> dict:
        return {"x": self.x[i], "y": self.y[i], "index": i}


class ToyNet(nn.Module):
    """Frozen 1x1x1 stem -> conv -> GELU -> dropout -> conv."""

    def __init__(self, hidden: int = 8, dropout: float = 0.0):
        super().__init__()
        self.stem = nn.Conv3d(TOY_CHANNELS, TOY_CHANNELS, 1)
        self.stem.requires_grad_(False)
        self.body = nn.Sequential(
            nn.Conv3d(TOY_CHANNELS, hidden, 3, padding=1),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Conv3d(hidden, TOY_CHANNELS, 3, padding=1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # [B, C, X, Y, Z] -> same
        return self.body(self.stem(x))


class ToyTask:
    """`Task` over `ToyDataset`: total = MSE + 0.1 L1 (both logged)."""

    name = "toy"

    def __init__(self, hidden: int = 8, dropout: float = 0.0):
        self.model = ToyNet(hidden, dropout)

    def collate(self, items: Sequence[dict]) -> dict:
        return {
            "x": torch.stack([it["x"] for it in items]),
            "y": torch.stack([it["y"] for it in items]),
            "index": torch.tensor([it["index"] for it in items]),
        }

    def loss(self, batch: dict) -> dict[str, torch.Tensor]:
        pred = self.model(batch["x"]).float()
        mse = torch.mean((pred - batch["y"]) ** 2)
        l1 = torch.mean(torch.abs(pred - batch["y"]))
        return {"total": mse + 0.1 * l1, "mse": mse, "l1": l1}
