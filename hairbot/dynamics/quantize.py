"""Vector quantization with an EMA codebook (paper: "State Latent Space Pre-training": "We use exponential
moving averages (EMA) to update codebooks"; VQ-VAE appendix A.1, VQ-VAE-2).

Each entry z of an embedding [B, d, *S] is replaced by its nearest code e_i (squared L2). The forward pass
returns z + sg(e - z) (straight-through: the decoder's gradient reaches the encoder unchanged) and the
commitment loss mean ||z - sg(e)||^2 (the caller weighs it, `LossConfig.commitment`).

Codebook update, once per forward pass while `training and updating` (VQ-VAE, App. A.1, with gamma = decay):

    n_i <- gamma n_i + (1 - gamma) |{j : z_j -> i}|           (counts, buffer `cluster_size`)
    m_i <- gamma m_i + (1 - gamma) sum_{j : z_j -> i} z_j      (sums, buffer `embed_sum`)
    n~_i = (n_i + eps) / (sum_k n_k + N eps) * sum_k n_k       (Laplace smoothing)
    e_i  = m_i / n~_i

Dead codes: a code assigned nothing in `dead_code_updates` consecutive updates is restarted at a random encoder
output of the current batch, with n_i = 1 and m_i = that output (so e_i = it after smoothing's small shift).
The codebook starts as the first training batch's encoder outputs (random picks), so no code starts dead.
Under torch.distributed the counts and sums are summed over ranks and restarts taken from rank 0.

Everything the codebook holds is a buffer, never a parameter: optimisers cannot touch it, and it moves only
when `self.training and self.updating` (`eval()` and `freeze()` stop it).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

from hairbot.dynamics.config import QuantizerConfig


@dataclass(frozen=True, eq=False)
class Quantized:
    """The output of a quantizer."""

    quantized: torch.Tensor
    """[B, d, *S] straight-through codes (value e, gradient to z)."""
    codes: torch.Tensor
    """[B, *S] int64 index of the nearest code."""
    commitment: torch.Tensor
    """[] mean ||z - sg(e)||^2."""
    latent: torch.Tensor
    """[B, d, *S] z, the encoder output that was quantized."""


def _distributed() -> bool:
    return dist.is_available() and dist.is_initialized()


class VectorQuantizer(nn.Module):
    """Nearest-code quantization of [B, d, *S] with an EMA codebook [N, d] (module docstring)."""

    def __init__(self, dim: int, config: QuantizerConfig = QuantizerConfig()):
        super().__init__()
        config.validate()
        self.dim = dim
        self.config = config
        self.updating = True
        """Whether training-mode forward passes move the codebook (see `freeze`)."""
        n = config.num_codes
        self.register_buffer("codebook", torch.randn(n, dim) * 0.1)  # [N, d]
        self.register_buffer("cluster_size", torch.zeros(n))  # [N], n_i
        self.register_buffer("embed_sum", self.codebook.clone())  # [N, d], m_i
        self.register_buffer("unused_updates", torch.zeros(n, dtype=torch.int64))  # [N]
        self.register_buffer("initialized", torch.zeros((), dtype=torch.bool))

    def freeze(self) -> VectorQuantizer:
        """Stop codebook updates for good (training mode included)."""
        self.updating = False
        return self

    @property
    def will_update(self) -> bool:
        """True when the next forward pass moves the codebook."""
        return self.training and self.updating

    def nearest(self, flat: torch.Tensor) -> torch.Tensor:
        """Index of the nearest code of each row: [M, d] -> [M] int64."""
        book = self.codebook
        d2 = flat.pow(2).sum(1, keepdim=True) - 2.0 * flat @ book.T + book.pow(2).sum(1)  # [M, N]
        return d2.argmin(dim=1)

    def forward(self, z: torch.Tensor) -> Quantized:
        """z [B, d, *S] -> `Quantized` (straight-through codes, indices, commitment)."""
        if z.dim() < 2 or z.shape[1] != self.dim:
            raise ValueError(f"VectorQuantizer: expected [B, {self.dim}, ...], got {tuple(z.shape)}")
        channels_last = z.movedim(1, -1)  # [B, *S, d]
        flat = channels_last.reshape(-1, self.dim).float()  # [M, d]
        if self.will_update and not bool(self.initialized):
            self._initialise(flat.detach())
        codes = self.nearest(flat.detach())  # [M]
        quantized = self.codebook[codes].view_as(channels_last).movedim(-1, 1).to(z.dtype)  # [B, d, *S]
        if self.will_update:  # after the lookup: this pass uses the codes it was assigned (as in VQ-VAE)
            self._update(flat.detach(), codes)
        commitment = (z - quantized.detach()).pow(2).mean()
        straight = z + (quantized - z).detach()
        return Quantized(
            quantized=straight, codes=codes.view(channels_last.shape[:-1]), commitment=commitment, latent=z
        )

    @torch.no_grad()
    def _initialise(self, flat: torch.Tensor) -> None:
        """Codes <- random rows of the first batch (with replacement if it has fewer rows than codes)."""
        pick = self._random_rows(flat, self.config.num_codes)
        self.codebook.copy_(pick)
        self.embed_sum.copy_(pick)
        self.cluster_size.fill_(1.0)
        self.initialized.fill_(True)

    def _random_rows(self, flat: torch.Tensor, count: int) -> torch.Tensor:
        if len(flat) >= count:
            rows = flat[torch.randperm(len(flat), device=flat.device)[:count]]
        else:
            rows = flat[torch.randint(len(flat), (count,), device=flat.device)]
        if _distributed():
            dist.broadcast(rows, 0)
        return rows

    @torch.no_grad()
    def _update(self, flat: torch.Tensor, codes: torch.Tensor) -> None:
        """One EMA step of counts, sums and codes, then dead-code restarts (module docstring)."""
        n, gamma, eps = self.config.num_codes, self.config.decay, self.config.epsilon
        counts = torch.bincount(codes, minlength=n).to(flat.dtype)  # [N]
        sums = torch.zeros(n, self.dim, dtype=flat.dtype, device=flat.device).index_add_(0, codes, flat)  # [N, d]
        if _distributed():
            dist.all_reduce(counts)
            dist.all_reduce(sums)
        self.cluster_size.mul_(gamma).add_(counts, alpha=1.0 - gamma)
        self.embed_sum.mul_(gamma).add_(sums, alpha=1.0 - gamma)
        total = self.cluster_size.sum()
        smoothed = (self.cluster_size + eps) / (total + n * eps) * total  # [N]
        self.codebook.copy_(self.embed_sum / smoothed[:, None])
        self.unused_updates.add_(1).masked_fill_(counts > 0, 0)
        limit = self.config.dead_code_updates
        if limit > 0:
            dead = self.unused_updates >= limit  # [N]
            count = int(dead.sum())
            if count:
                fresh = self._random_rows(flat, count)  # [count, d]
                self.codebook[dead] = fresh
                self.embed_sum[dead] = fresh
                self.cluster_size[dead] = 1.0
                self.unused_updates[dead] = 0

    def usage(self) -> float:
        """Fraction of codes whose EMA count exceeds 1e-3 (a health figure for training logs)."""
        return float((self.cluster_size > 1e-3).float().mean())


class ProjectedQuantizer(nn.Module):
    """A 1x1x1 convolution to d channels, then `VectorQuantizer` (paper: "projected to d = 32 and quantized")."""

    def __init__(self, in_channels: int, dim: int, config: QuantizerConfig = QuantizerConfig()):
        super().__init__()
        self.project = nn.Conv3d(in_channels, dim, kernel_size=1)
        self.quantizer = VectorQuantizer(dim, config)

    def forward(self, h: torch.Tensor) -> Quantized:
        """h [B, C, X, Y, Z] -> `Quantized` of the projection [B, d, X, Y, Z]."""
        return self.quantizer(self.project(h))
