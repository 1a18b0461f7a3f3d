"""PC-GNN's losses on hand-built point sets: Chamfer of a set with itself is 0 and of a hand-computed pair is
its value; the bidirectional cosine is 0 for v against -v (sign-invariant) and 1 for orthogonal directions;
gradients stay finite where points coincide."""

from __future__ import annotations

import pytest
import torch

from hairbot.dynamics.point_losses import PointLossConfig, bidirectional_cosine, chamfer_distance, point_losses
from hairbot.errors import ConfigError


def cloud(n=50, seed=0):
    g = torch.Generator().manual_seed(seed)
    xyz = torch.rand(2, n, 3, generator=g) * 0.3
    dirs = torch.randn(2, n, 3, generator=g)
    return xyz, dirs / dirs.norm(dim=-1, keepdim=True)


def test_chamfer_of_a_set_with_itself_is_zero_and_a_hand_built_pair():
    xyz, _ = cloud()
    assert float(chamfer_distance(xyz, xyz)) == 0.0
    p = torch.tensor([[[0.0, 0.0, 0.0]]])
    q = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    # p -> q: 0; q -> p: (0 + 1) / 2; half their sum
    assert float(chamfer_distance(p, q)) == pytest.approx(0.25)
    shifted = xyz + torch.tensor([0.0, 0.0, 1e-3])  # far below the points' spacing: every pair is its shift
    assert float(chamfer_distance(xyz, shifted)) == pytest.approx(1e-3, rel=1e-3)


def test_bidirectional_cosine_is_sign_invariant():
    xyz, dirs = cloud()
    assert float(bidirectional_cosine(xyz, dirs, xyz, -dirs)) == pytest.approx(0.0, abs=1e-6)
    assert float(bidirectional_cosine(xyz, dirs, xyz, dirs)) == pytest.approx(0.0, abs=1e-6)
    ex, ey = torch.tensor([[[1.0, 0.0, 0.0]]]), torch.tensor([[[0.0, 1.0, 0.0]]])
    origin = torch.zeros(1, 1, 3)
    assert float(bidirectional_cosine(origin, ex, origin, ey)) == pytest.approx(1.0)


def test_total_and_gradients_where_points_coincide():
    xyz, dirs = cloud()
    pred = xyz.clone().requires_grad_(True)
    losses = point_losses(pred, dirs, xyz, dirs, PointLossConfig(chamfer=2.0, length_scale_m=0.5))
    assert set(losses) == {"chamfer", "cosine", "total"}
    torch.testing.assert_close(losses["total"], 2.0 * losses["chamfer"] / 0.5 + losses["cosine"])
    losses["total"].backward()
    assert torch.isfinite(pred.grad).all()
    with pytest.raises(ConfigError, match="length_scale_m"):
        PointLossConfig(length_scale_m=0.0).validate()
