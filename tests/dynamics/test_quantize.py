"""The EMA vector quantizer: the documented update rule by hand on two codes, straight-through gradients,
dead-code restarts, first-batch initialisation, and no codebook movement in eval or frozen mode."""

from __future__ import annotations

import pytest
import torch

from hairbot.dynamics.config import QuantizerConfig
from hairbot.dynamics.quantize import ProjectedQuantizer, VectorQuantizer
from tests.dynamics._tiny import one_torch_thread  # noqa: F401


def two_codes(decay: float = 0.5, dead: int = 0, eps: float = 1e-5) -> VectorQuantizer:
    vq = VectorQuantizer(2, QuantizerConfig(num_codes=2, decay=decay, epsilon=eps, dead_code_updates=dead))
    with torch.no_grad():
        vq.codebook.copy_(torch.tensor([[0.0, 0.0], [10.0, 10.0]]))
        vq.embed_sum.copy_(vq.codebook)
        vq.cluster_size.fill_(1.0)
        vq.initialized.fill_(True)
    return vq


def test_ema_update_follows_the_documented_rule_on_two_codes():
    vq = two_codes(decay=0.5, eps=1e-5).train()
    z = torch.tensor([[1.0, 0.0], [0.0, 1.0], [9.0, 9.0]]).T[None].requires_grad_(True)  # [B=1, d=2, S=3]
    out = vq(z)
    # Assigned with the codebook before the update; quantized holds those codes.
    assert out.codes.tolist() == [[0, 0, 1]]
    torch.testing.assert_close(out.quantized.detach()[0].T, torch.tensor([[0.0, 0.0], [0.0, 0.0], [10.0, 10.0]]))
    # counts [2, 1], sums [[1, 1], [9, 9]]; n = 0.5 [1, 1] + 0.5 [2, 1]; m = 0.5 e_old + 0.5 sums
    n = torch.tensor([1.5, 1.0])
    m = torch.tensor([[0.5, 0.5], [9.5, 9.5]])
    smoothed = (n + 1e-5) / (n.sum() + 2e-5) * n.sum()
    torch.testing.assert_close(vq.cluster_size, n)
    torch.testing.assert_close(vq.embed_sum, m)
    torch.testing.assert_close(vq.codebook, m / smoothed[:, None])
    torch.testing.assert_close(vq.codebook, torch.tensor([[1 / 3, 1 / 3], [9.5, 9.5]]), atol=1e-4, rtol=0)
    # commitment = mean ||z - e||^2 over the 6 entries: (1 + 1 + 1 + 1) / 6
    assert float(out.commitment.detach()) == pytest.approx(4 / 6)
    out.quantized.sum().backward()  # straight-through: d quantized / d z = identity
    torch.testing.assert_close(z.grad, torch.ones_like(z))


def test_eval_and_frozen_quantizers_never_move_their_codebook():
    z = torch.randn(2, 2, 5)
    for vq in (two_codes().eval(), two_codes().freeze().train()):
        before = {k: v.clone() for k, v in vq.state_dict().items()}
        vq(z)
        assert all(torch.equal(before[k], v) for k, v in vq.state_dict().items())
        assert not vq.will_update
    assert not list(two_codes().parameters()), "the codebook must be buffers, not parameters"


def test_dead_codes_restart_at_current_encoder_outputs():
    vq = two_codes(decay=0.9, dead=2).train()
    z = (torch.randn(1, 2, 8) * 0.1).requires_grad_(False)  # everything goes to code 0
    vq(z)
    assert vq.unused_updates.tolist() == [0, 1]
    assert vq.codebook[1, 0] > 5.0  # not yet restarted
    vq(z)
    rows = z[0].T  # [8, 2]
    assert ((rows - vq.codebook[1]).abs().sum(1) < 1e-6).any(), "code 1 must restart at one of the inputs"
    assert vq.unused_updates.tolist() == [0, 0] and float(vq.cluster_size[1]) == 1.0


def test_first_training_batch_initialises_the_codebook_from_encoder_outputs():
    pq = ProjectedQuantizer(3, 2, QuantizerConfig(num_codes=4)).train()
    h = torch.randn(2, 3, 2, 2, 2)
    out = pq(h)
    assert bool(pq.quantizer.initialized)
    z = out.latent.detach().movedim(1, -1).reshape(-1, 2)
    distances = torch.cdist(pq.quantizer.codebook, z).min(dim=1).values
    assert out.quantized.shape == (2, 2, 2, 2, 2) and out.codes.shape == (2, 2, 2, 2)
    # after one EMA step every code is still close to the encoder outputs it was drawn from
    assert float(distances.max()) < float(z.norm(dim=1).max())
