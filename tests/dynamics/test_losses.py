"""The composite loss by hand: focal, soft Dice, the sign-symmetric orientation L1 and the weighted total."""

from __future__ import annotations

import math

import pytest
import torch

from hairbot.dynamics.losses import LossConfig, focal_loss, hair_losses, orientation_loss, soft_dice_loss
from hairbot.errors import ConfigError
from tests.dynamics._tiny import one_torch_thread  # noqa: F401


def test_focal_loss_by_hand():
    logits = torch.zeros(1, 2)  # p = 0.5 everywhere
    target = torch.tensor([[1.0, 0.0]])
    # positive: -alpha (1 - 0.5)^2 log 0.5; negative: -(1 - alpha) (0.5)^2 log 0.5
    expected = 0.5 * (0.25 * 0.25 * math.log(2) + 0.75 * 0.25 * math.log(2))
    assert float(focal_loss(logits, target, alpha=0.25, gamma=2.0)) == pytest.approx(expected)
    # gamma 0, alpha 0.5: half the binary cross-entropy
    x, t = torch.tensor([[2.0, -1.0, 0.3]]), torch.tensor([[1.0, 1.0, 0.0]])
    bce = torch.nn.functional.binary_cross_entropy_with_logits(x, t)
    assert float(focal_loss(x, t, alpha=0.5, gamma=0.0)) == pytest.approx(0.5 * float(bce))
    # confident and right: nearly zero
    assert float(focal_loss(torch.tensor([[20.0, -20.0]]), target)) < 1e-9


def test_soft_dice_loss_by_hand():
    logits = torch.zeros(1, 4)  # p = 0.5
    target = torch.tensor([[1.0, 1.0, 0.0, 0.0]])
    # 1 - (2 * 1 + 1) / (2 + 2 + 1)
    assert float(soft_dice_loss(logits, target, smooth=1.0)) == pytest.approx(0.4)
    perfect = torch.tensor([[30.0, 30.0, -30.0, -30.0]])
    assert float(soft_dice_loss(perfect, target)) == pytest.approx(0.0, abs=1e-6)


def test_orientation_loss_is_symmetric_in_sign_and_counts_occupied_voxels_only():
    pred = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]])  # [B=1, V=3, 3]
    true = torch.tensor([[[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    occupied = torch.tensor([[True, True, False]])
    # voxel 0: v against -v -> 0; voxel 1: |(-1, 0, 1)|_1 = |(1, 0, 1)|_1 = 2; voxel 2 unoccupied
    assert float(orientation_loss(pred, true, occupied)) == pytest.approx(1.0)
    assert float(orientation_loss(pred, true, torch.zeros_like(occupied))) == 0.0


def test_total_is_the_weighted_sum():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(2, 3, 3, 3, generator=g)
    occ = torch.rand(2, 3, 3, 3, generator=g) < 0.5
    ori = torch.nn.functional.normalize(torch.randn(2, 3, 3, 3, 3, generator=g), dim=-1)
    true = torch.nn.functional.normalize(torch.randn(2, 3, 3, 3, 3, generator=g), dim=-1)
    config = LossConfig(focal=2.0, dice=0.5, orientation=3.0, commitment=0.25)
    terms = hair_losses(logits, ori, occ, true, [torch.tensor(1.0), torch.tensor(3.0)], config)
    assert float(terms["commitment"]) == 4.0
    expected = 2.0 * terms["focal"] + 0.5 * terms["dice"] + 3.0 * terms["orientation"] + 0.25 * 4.0
    assert float(terms["total"]) == pytest.approx(float(expected))
    with pytest.raises(ConfigError, match=r"LossConfig\.dice: expected a finite weight >= 0, got -1\.0"):
        LossConfig(dice=-1.0).validate()
