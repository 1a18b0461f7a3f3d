"""The PC-GNN baseline (paper: appendix "Method Implementation", "PC-GNN Baseline"; RoboCraft, Shi et al. 2022,
whose dynamics model is DPI-Net's / PropNet's particle graph network): hair as 2,000 oriented points, the tool
as 10 points on its centre line, a graph of each hair point's 10 nearest points, 10 message-passing steps; it
predicts every hair point's position and orientation after the motion. No pre-training.

RoboCraft rolls its model out one tool step at a time; here one rollout step per key-pose interval, k = 0 .. K-2
(K = 16: 15 steps), the graph rebuilt from the current positions at every step:

    x [B, P, 3] m, o [B, P, 3] unit             hair points (sampled from the state's occupied voxel centres)
    t_k [B, T, 3] m = tip_k + s axis_k L         tool points, s = 0 .. 1 in T steps (L: tool length)
    nodes: hair [o, (x - c) / h, 0, 0] and tool [axis_k, (t_k - c) / h, 1, (t_{k+1} - t_k) / r]  # [B, P+T, 10]
    edges: hair receiver i <- its `neighbours` nearest nodes j within r (hair or tool; not itself)
           features [n_i, n_j, (x_j - x_i) / r, |x_j - x_i| / r, |cos(o_i, o_j)|]
    e_i = E_n(n_i), f_ij = E_e(edge_ij)                                   # [.., H] encoders (2-layer MLPs)
    repeat `propagation_steps`:  g_ij = R([f_ij, e_i, e_j]);  e_i = e_i + N([E_n(n_i), sum_j g_ij])
    (dx, do) = D(e_i);  x <- x + r dx;  o <- normalise(o + do)           # predictor, hair points only

R and N are one linear layer + ReLU each (RoboCraft's propagators); the predictor D is a layer norm and a 2-layer
MLP whose last layer starts at zero, so the untrained model is the identity (ours: a random one throws points
metres away over 15 steps; without the norm, the residual effects grow over the propagation steps and a small
weight change moves every point by centimetres per rollout step). Memory: every propagation step keeps about two
[B, P, neighbours, H] tensors for the backward pass, 150 steps per sample at the paper's K and step count:
about 3 GiB per sample at H 128 in float32 (estimate, not measured; bf16 autocast halves it).

c, h: the grid box's centre and half extent (positions in [-1, 1]); r: `radius_m`. The predicted points become
a `HairState` by `voxelize_points_torch` (occupancy where a point falls, structure-tensor orientation). Losses:
`hairbot.dynamics.point_losses` against points sampled from the true next state.
"""

from __future__ import annotations

import torch
from torch import nn

from hairbot.dynamics.baseline_config import PointGNNConfig
from hairbot.dynamics.network import DynamicsNetwork
from hairbot.dynamics.point_losses import PointLossConfig, point_losses
from hairbot.errors import ConfigError
from hairbot.state.grid import GridConfig, HairState, canonical_sign
from hairbot.state.voxelize import voxelize_points_torch

NODE_FEATURES = 10
"""Per node: orientation (3), normalised position (3), tool flag (1), displacement / r (3)."""


def state_points(
    occupancy: torch.Tensor,
    orientation: torch.Tensor,
    grid: GridConfig,
    count: int,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """`count` occupied voxel centres of each state with their orientations: occupancy [B, X, Y, Z] bool,
    orientation [B, X, Y, Z, 3] -> (xyz [B, count, 3] m, dirs [B, count, 3], nonempty [B] bool).

    A uniform random subset without replacement where a state has at least `count` occupied voxels, with
    replacement where it has fewer; an empty state gets `count` copies of the grid centre (nonempty False).
    Random draws come from `generator` (CPU) or the global CPU generator."""
    device = occupancy.device
    origin = torch.tensor(grid.origin_m, dtype=torch.float32, device=device)
    centre = origin + 0.5 * grid.voxel_m * torch.tensor(grid.shape, dtype=torch.float32, device=device)
    xyz, dirs, nonempty = [], [], []
    for occ, ori in zip(occupancy, orientation):
        idx = occ.nonzero()  # [M, 3]
        m = len(idx)
        if m == 0:
            xyz.append(centre.expand(count, 3))
            dirs.append(torch.tensor([0.0, 0.0, 1.0], device=device).expand(count, 3))
            nonempty.append(False)
            continue
        if m >= count:
            pick = torch.rand(m, generator=generator).argsort()[:count]
        else:
            pick = torch.randint(m, (count,), generator=generator)
        idx = idx[pick.to(device)]
        xyz.append(origin + (idx.float() + 0.5) * grid.voxel_m)
        dirs.append(ori[idx[:, 0], idx[:, 1], idx[:, 2]].float())
        nonempty.append(True)
    return torch.stack(xyz), torch.stack(dirs), torch.tensor(nonempty, device=device)


def _mlp(inputs: int, hidden: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))


def _gather(nodes: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """nodes [B, N, C], index [B, P, n] -> [B, P, n, C]."""
    b, p, n = index.shape
    flat = nodes.gather(1, index.reshape(b, p * n, 1).expand(b, p * n, nodes.shape[-1]))
    return flat.view(b, p, n, nodes.shape[-1])


class PointGNNDynamics(DynamicsNetwork):
    """The PC-GNN baseline (module docstring)."""

    display_name = "pc-gnn"

    def __init__(self, config: PointGNNConfig):
        super().__init__()
        self.config = config.validate()
        h = config.hidden
        self.node_encoder = _mlp(NODE_FEATURES, h, h)
        self.edge_encoder = _mlp(2 * NODE_FEATURES + 5, h, h)
        # R([f_ij, e_i, e_j]) = relu(W_f f_ij + W_r e_i + W_s e_j + b), one linear layer on the concatenation,
        # split so that W_r e and W_s e are computed per node and only gathered per edge
        self.relation_edge = nn.Linear(h, h)
        self.relation_receiver = nn.Linear(h, h, bias=False)
        self.relation_sender = nn.Linear(h, h, bias=False)
        self.node_update = nn.Sequential(nn.Linear(2 * h, h), nn.ReLU())
        self.predictor = nn.Sequential(nn.LayerNorm(h), _mlp(h, h, 6))  # normalised: the effects grow per step
        nn.init.zeros_(self.predictor[-1][-1].weight)  # the untrained model moves nothing: it starts as identity
        nn.init.zeros_(self.predictor[-1][-1].bias)
        grid = config.grid
        half = 0.5 * grid.voxel_m * torch.tensor(grid.shape, dtype=torch.float32)
        self.register_buffer("box_centre", torch.tensor(grid.origin_m, dtype=torch.float32) + half, persistent=False)
        self.register_buffer("box_half", half, persistent=False)
        self.register_buffer("tool_s", torch.linspace(0.0, 1.0, config.tool_points), persistent=False)

    def tool_points(self, tips: torch.Tensor, axes: torch.Tensor) -> torch.Tensor:
        """tips, axes [B, K, 3] -> tool points [B, K, T, 3] m on each key pose's centre line, tip to flange."""
        length = self.config.motion.tool_length_m
        return tips[:, :, None] + self.tool_s[None, None, :, None] * length * axes[:, :, None]

    def step(self, x: torch.Tensor, o: torch.Tensor, tool: torch.Tensor, tool_next: torch.Tensor, axis: torch.Tensor):
        """One rollout step: hair x, o [B, P, 3], tool points now and next [B, T, 3], tool axis [B, 3] ->
        (x', o') [B, P, 3] each (module docstring)."""
        cfg = self.config
        r = cfg.radius_m
        b, p, _ = x.shape
        t = tool.shape[1]
        positions = torch.cat([x, tool], dim=1)  # [B, N, 3], N = P + T
        hair_nodes = torch.cat([o, (x - self.box_centre) / self.box_half, x.new_zeros(b, p, 4)], dim=-1)
        tool_nodes = torch.cat(
            [
                axis[:, None].expand(b, t, 3),
                (tool - self.box_centre) / self.box_half,
                x.new_ones(b, t, 1),
                (tool_next - tool) / r,
            ],
            dim=-1,
        )
        nodes = torch.cat([hair_nodes, tool_nodes], dim=1)  # [B, N, 10]
        with torch.no_grad():
            d = torch.cdist(x, positions)  # [B, P, N]
            d.diagonal(dim1=1, dim2=2).fill_(float("inf"))  # no self-edges (hair i is node i)
            k = min(cfg.neighbours, positions.shape[1] - 1)
            dist, senders = d.topk(k, dim=-1, largest=False)  # [B, P, k]
            mask = (dist <= r).float()[..., None]  # [B, P, k, 1]
        rel = _gather(positions, senders) - x[:, :, None]  # [B, P, k, 3]
        sender_nodes = _gather(nodes, senders)  # [B, P, k, 10]
        receiver_nodes = hair_nodes[:, :, None].expand_as(sender_nodes)
        cos = (receiver_nodes[..., :3] * sender_nodes[..., :3]).sum(-1, keepdim=True).abs()
        length = rel.square().sum(-1, keepdim=True).clamp_min(1e-12).sqrt()
        edges = torch.cat([receiver_nodes, sender_nodes, rel / r, length / r, cos], dim=-1)
        edge_code = self.relation_edge(self.edge_encoder(edges))  # [B, P, k, H], W_f f_ij + b
        node_code = self.node_encoder(nodes)  # [B, N, H]
        effect = node_code
        for _ in range(cfg.propagation_steps):
            to_sender = _gather(self.relation_sender(effect), senders)  # [B, P, k, H]
            to_receiver = self.relation_receiver(effect[:, :p])[:, :, None]  # [B, P, 1, H]
            messages = torch.relu(edge_code + to_receiver + to_sender) * mask
            hair = effect[:, :p] + self.node_update(torch.cat([node_code[:, :p], messages.sum(2)], dim=-1))
            effect = torch.cat([hair, effect[:, p:]], dim=1)  # tool nodes are driven, not updated
        delta = self.predictor(effect[:, :p])  # [B, P, 6]
        o = o + delta[..., 3:]
        return x + r * delta[..., :3], o / o.norm(dim=-1, keepdim=True).clamp_min(1e-6)

    def rollout(self, x: torch.Tensor, o: torch.Tensor, tips: torch.Tensor, axes: torch.Tensor):
        """Hair points x, o [B, P, 3] and key poses tips, axes [B, K, 3] -> the points after the motion."""
        if tips.shape[1] != self.config.motion.num_poses or axes.shape != tips.shape:
            raise ConfigError(
                f"PointGNNDynamics: expected key poses [B, {self.config.motion.num_poses}, 3], got tips "
                f"{tuple(tips.shape)} and axes {tuple(axes.shape)}"
            )
        tool = self.tool_points(tips.float(), axes.float())  # [B, K, T, 3]
        for k in range(tool.shape[1] - 1):
            x, o = self.step(x, o, tool[:, k], tool[:, k + 1], axes[:, k].float())
        return x, o

    def forward(
        self,
        xyz: torch.Tensor,
        dirs: torch.Tensor,
        tips: torch.Tensor,
        axes: torch.Tensor,
        target: tuple[torch.Tensor, torch.Tensor] | None = None,
        loss: PointLossConfig = PointLossConfig(),
    ) -> tuple[tuple[torch.Tensor, torch.Tensor], dict[str, torch.Tensor]]:
        """Predicted hair points (xyz, dirs [B, P, 3]) after the motions of key poses [B, K, 3], and the
        losses against target points (xyz, dirs [B, Q, 3]) (without a target: none)."""
        if xyz.dim() != 3 or xyz.shape[-1] != 3 or dirs.shape != xyz.shape or tips.shape[0] != xyz.shape[0]:
            raise ConfigError(
                f"PointGNNDynamics: expected points [B, P, 3] and key poses [B, K, 3], got {tuple(xyz.shape)}, "
                f"{tuple(dirs.shape)} and {tuple(tips.shape)}"
            )
        device = self.box_centre.device
        pred = self.rollout(xyz.to(device).float(), dirs.to(device).float(), tips.to(device), axes.to(device))
        if target is None:
            return pred, {}
        return pred, point_losses(*pred, target[0].to(device), target[1].to(device), loss)

    def predict_next(
        self, states: HairState, tips: torch.Tensor, axes: torch.Tensor, threshold: float = 0.5
    ) -> HairState:
        """Points of the states (seeded: the same states give the same points) -> rollout -> voxelized.
        `threshold` is unused (the occupancy is where the predicted points fall)."""
        generator = torch.Generator().manual_seed(0)
        occ = torch.as_tensor(states.occupancy, device=self.box_centre.device)
        ori = torch.as_tensor(states.orientation, device=self.box_centre.device)
        xyz, dirs, nonempty = state_points(occ, ori, self.config.grid, self.config.points, generator)
        (xyz, dirs), _ = self(xyz, dirs, tips, axes)
        valid = nonempty[:, None].expand(xyz.shape[:2]).contiguous()
        return voxelize_points_torch(xyz, canonical_sign(dirs), self.config.grid, valid=valid)
