"""Strand-segment reconstruction: short polylines traced through a state's orientation field.

Paper, appendix "Formal Definitions of the Evaluation Metrics" (CD_strand) and "More Details on Closed-loop Hair
Styling" (the planning cost): strand segments are reconstructed from oriented points and compared as polylines.
The paper gives no tracing rule; this one is:

1. Seeds: `num_seeds` candidates (occupied voxels of a grid, or real points of a cloud), the ones with the
   largest of a fixed random key per voxel / point index (from `seed`). The keys are the same for every state,
   so grids that share occupancy share most seeds, which keeps the planning cost of nearly equal states nearly
   equal (common random numbers).
2. From each seed (voxel centre, or the point), step `step_m` along the field both ways (+d and -d of the
   seed's orientation), up to `max_steps` steps each way (Euler steps). The field at a position, each sample
   flipped to agree with the current stepping direction (orientation is a line) and the blend normalised:
   - grids (`trace_segments`, the planner's fast path): the trilinear blend of the orientations of the
     occupied voxels among the 8 nearest voxel centres, O(1) lookups per step;
   - point clouds (`trace_point_segments`): the points within `point_radius_m`, weight (1 - d^2/r^2)^2.
3. A new vertex is accepted only while it stays in occupied space and the field there turns at most
   `max_turn_deg` from the previous stepping direction; the first rejected vertex ends that direction.
   Occupied space: for grids, trilinear occupancy of the 8 nearest voxel centres above `min_occupancy`
   (default 0: at least one of them occupied, where the field is defined); for clouds, some point within
   `point_radius_m`. Requiring the voxel holding the vertex to be occupied instead ends most traces after one
   or two steps: a 50K-point grid of 2K strands is full of one-voxel holes, and a strand a voxel wide running
   diagonally leaves its voxels at every step. A sparse cloud (the 2K-point protocol) has no usable grid at
   5 mm, hence the point field.

Result, `Segments`: vertices [*B, M, L, 3] with L = 2 * max_steps + 1 (backward trace reversed, seed at index
max_steps, forward trace) and valid [*B, M, L]; the valid vertices of each segment are one contiguous run. A seed
whose neighbours all fail is a one-vertex segment (a point); a missing seed (fewer candidates than num_seeds)
has no valid vertex.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from hairbot.errors import ConfigError
from hairbot.state.grid import HairState


@dataclass(kw_only=True, frozen=True)
class SegmentConfig:
    """How strand segments are traced through an orientation field."""

    num_seeds: int = 256
    """Segments per state (seed voxels)."""
    step_m: float = 0.005
    """Length of one tracing step, m (one 5 mm voxel: the resolution of the field)."""
    max_steps: int = 4
    """Steps per direction; a segment has at most 2 * max_steps + 1 vertices (default: 9 vertices, 4 cm)."""
    max_turn_deg: float = 30.0
    """Tracing stops where the field turns more than this between consecutive steps, degrees."""
    min_occupancy: float = 0.0
    """Grids: tracing stops where the trilinear occupancy of the 8 nearest voxel centres is not above this
    (0: stop only where none of them is occupied)."""
    point_radius_m: float = 0.01
    """Point clouds: the field at a position blends the points within this radius; tracing stops where there
    is none (2 cm across: a 2K-point cloud of a head of hair has points about 7 mm apart)."""
    seed: int = 0
    """Seed of the per-voxel random keys that pick the seed voxels."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if self.num_seeds < 1:
            raise ConfigError(f"SegmentConfig.num_seeds: expected >= 1, received {self.num_seeds}")
        if not (math.isfinite(self.step_m) and self.step_m > 0):
            raise ConfigError(f"SegmentConfig.step_m: expected a finite value > 0 m, received {self.step_m}")
        if self.max_steps < 0:
            raise ConfigError(f"SegmentConfig.max_steps: expected >= 0, received {self.max_steps}")
        if not 0.0 <= self.max_turn_deg <= 90.0:
            raise ConfigError(f"SegmentConfig.max_turn_deg: expected a value in [0, 90], received {self.max_turn_deg}")
        if not (math.isfinite(self.point_radius_m) and self.point_radius_m > 0):
            raise ConfigError(
                f"SegmentConfig.point_radius_m: expected a finite value > 0 m, received {self.point_radius_m}"
            )
        if not 0.0 <= self.min_occupancy < 1.0:
            raise ConfigError(f"SegmentConfig.min_occupancy: expected a value in [0, 1), received {self.min_occupancy}")

    @property
    def num_vertices(self) -> int:
        """L, the vertex slots of a segment."""
        return 2 * self.max_steps + 1


@dataclass(frozen=True, eq=False)
class Segments:
    """Padded polylines: vertices [*B, M, L, 3] m and valid [*B, M, L] bool (one contiguous run per segment)."""

    vertices: torch.Tensor
    valid: torch.Tensor

    def __post_init__(self) -> None:
        v, m = self.vertices, self.valid
        if v.dim() < 3 or v.shape[-1] != 3 or tuple(m.shape) != tuple(v.shape[:-1]) or m.dtype != torch.bool:
            raise ConfigError(
                f"Segments: expected vertices [*B, M, L, 3] and valid bool [*B, M, L], received "
                f"{tuple(v.shape)} and {m.dtype} {tuple(m.shape)}"
            )

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.vertices.shape[:-3])

    @staticmethod
    def from_polylines(
        polylines: Sequence[np.ndarray | torch.Tensor],
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float64,
    ) -> "Segments":
        """Pack polylines (each [n_i >= 1, 3]) into one unbatched `Segments` [M, max(n_i, 2), 3]."""
        if len(polylines) == 0:
            raise ConfigError("Segments.from_polylines: expected at least one polyline, received none")
        lines = [torch.as_tensor(p, dtype=dtype, device=device) for p in polylines]
        for i, p in enumerate(lines):
            if p.dim() != 2 or p.shape[-1] != 3 or len(p) < 1:
                raise ConfigError(f"Segments.from_polylines: polyline {i} must be [n>=1, 3], received {tuple(p.shape)}")
        length = max(2, max(len(p) for p in lines))
        vertices = torch.zeros(len(lines), length, 3, dtype=dtype, device=device)
        valid = torch.zeros(len(lines), length, dtype=torch.bool, device=device)
        for i, p in enumerate(lines):
            vertices[i, : len(p)] = p
            valid[i, : len(p)] = True
        return Segments(vertices=vertices, valid=valid)

    def to_polylines(self) -> list[np.ndarray]:
        """The valid runs of an unbatched `Segments` as numpy polylines (segments with no vertex left out)."""
        if self.batch_shape:
            raise ConfigError(f"Segments.to_polylines: expected unbatched segments, received batch {self.batch_shape}")
        v = self.vertices.detach().cpu().numpy()
        m = self.valid.detach().cpu().numpy()
        return [v[i][m[i]] for i in range(len(v)) if m[i].any()]

    def anchors(self) -> torch.Tensor:
        """Mean of the valid vertices of each segment (0 where none), [*B, M, 3]."""
        w = self.valid.to(self.vertices.dtype)
        return (self.vertices * w[..., None]).sum(-2) / w.sum(-1).clamp_min(1.0)[..., None]


@lru_cache(maxsize=8)
def _seed_keys(count: int, seed: int, device: str) -> torch.Tensor:
    """[count] uniform keys drawn on the CPU (the same on every device), cached: the planner asks every step."""
    return torch.rand(count, generator=torch.Generator().manual_seed(seed)).to(device)


def _seed_indices(candidate: torch.Tensor, config: SegmentConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """candidate [B, N] bool (occupied voxels or real points) -> (index [B, M], seed exists [B, M]): the
    candidates with the largest fixed random key, the same keys for every batch item and device."""
    keys = _seed_keys(candidate.shape[-1], config.seed, str(candidate.device))  # [N]
    score = torch.where(candidate, keys, torch.full_like(keys, -1.0))
    count = min(config.num_seeds, candidate.shape[-1])
    best, index = torch.topk(score, count, dim=-1)
    if count < config.num_seeds:  # a grid smaller than num_seeds voxels: pad with missing seeds
        pad = config.num_seeds - count
        index = torch.cat([index, index[:, :1].expand(-1, pad)], dim=-1)
        best = torch.cat([best, torch.full_like(best[:, :1], -1.0).expand(-1, pad)], dim=-1)
    return index, best >= 0


class _GridField:
    """The field of a batch of grids: sign-aligned trilinear blend of the 8 nearest voxel orientations."""

    _CORNERS = torch.tensor([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])  # [8, 3]

    def __init__(self, state: HairState, min_occupancy: float):
        self.grid = state.grid
        batch = state.occupancy.shape[0]
        device = state.occupancy.device
        self.min_occupancy = min_occupancy
        self.occupancy = state.occupancy.reshape(-1)  # [B*V]
        self.orientation = state.orientation.reshape(-1, 3).to(torch.float32)  # [B*V, 3]
        self.offset = (torch.arange(batch, device=device) * self.grid.num_voxels).view(batch, 1, 1)
        self.corners = self._CORNERS.to(device)
        self.shape = torch.tensor(self.grid.shape, device=device)

    def sample(self, points: torch.Tensor, along: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points, along [B, M, 2, 3] -> (unit direction signed to agree with `along` [B, M, 2, 3],
        in occupied space [B, M, 2]: trilinear occupancy above min_occupancy)."""
        g = self.grid.world_to_grid(points) - 0.5  # voxel centres at integer coordinates
        base = torch.floor(g)
        frac = g - base
        corner = base.long()[..., None, :] + self.corners  # [B, M, 2, 8, 3]
        inside = ((corner >= 0) & (corner < self.shape)).all(-1)
        flat = self.grid.flat_index(torch.minimum(corner.clamp_min(0), self.shape - 1)) + self.offset[..., None]
        weight = torch.where(self.corners.bool(), frac[..., None, :], 1.0 - frac[..., None, :]).prod(-1)
        weight = weight * (inside & self.occupancy[flat]).to(weight.dtype)  # [B, M, 2, 8]
        v = self.orientation[flat]  # [B, M, 2, 8, 3]
        sign = torch.where((v * along[..., None, :]).sum(-1) < 0, -1.0, 1.0)
        blend = (v * (weight * sign)[..., None]).sum(-2)
        unit = blend / blend.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        return unit, weight.sum(-1) > self.min_occupancy


class _PointField:
    """The field of a batch of oriented point clouds: sign-aligned blend of the points within a radius."""

    def __init__(self, xyz: torch.Tensor, dirs: torch.Tensor, valid: torch.Tensor, radius_m: float):
        self.xyz = xyz  # [B, P, 3]
        self.dirs = dirs  # [B, P, 3] unit
        self.valid = valid  # [B, P]
        self.radius_m = radius_m

    def sample(self, points: torch.Tensor, along: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """points, along [B, M, 2, 3] -> (unit direction signed to agree with `along`, in occupied space
        [B, M, 2]: some point within the radius). Point weight (1 - d^2 / r^2)^2 inside the radius."""
        batch = points.shape[0]
        query = points.reshape(batch, -1, 3)  # [B, Q, 3]
        heading = along.reshape(batch, -1, 3)
        rows = max(1, _CHUNK_ELEMENTS // max(1, batch * self.xyz.shape[1]))
        units, near = [], []
        for lo in range(0, query.shape[1], rows):
            q = query[:, lo : lo + rows]
            d2 = torch.cdist(q, self.xyz).square()  # [B, q, P]
            weight = (1.0 - d2 / self.radius_m**2).clamp_min(0.0).square() * self.valid[:, None, :]
            sign = torch.where(heading[:, lo : lo + rows] @ self.dirs.transpose(1, 2) < 0, -1.0, 1.0)
            blend = (weight * sign) @ self.dirs  # [B, q, 3]
            units.append(blend / blend.norm(dim=-1, keepdim=True).clamp_min(1e-12))
            near.append((weight > 0).any(-1))
        return torch.cat(units, 1).reshape(points.shape), torch.cat(near, 1).reshape(points.shape[:-1])


_CHUNK_ELEMENTS = 1 << 24
"""Largest [B, queries, points] block the point field builds at once (64 MiB of float32)."""


def _grow(
    seed_xyz: torch.Tensor,
    seed_dir: torch.Tensor,
    seed_ok: torch.Tensor,
    field: _GridField | _PointField,
    config: SegmentConfig,
) -> Segments:
    """Trace both ways from seeds [B, M, 3] (directions [B, M, 3], existence [B, M]) -> Segments [B, M, L, 3]."""
    position = seed_xyz[:, :, None, :].expand(-1, -1, 2, -1)  # [B, M, 2 (forward, backward), 3]
    direction = torch.stack([seed_dir, -seed_dir], dim=2)
    alive = seed_ok[:, :, None].expand(-1, -1, 2)
    min_cos = math.cos(math.radians(config.max_turn_deg))
    steps, accepted = [], []
    for _ in range(config.max_steps):
        candidate = position + config.step_m * direction
        new_direction, occupied = field.sample(candidate, direction)
        accept = alive & occupied & ((new_direction * direction).sum(-1) >= min_cos)
        steps.append(candidate)
        accepted.append(accept)
        position = torch.where(accept[..., None], candidate, position)
        direction = torch.where(accept[..., None], new_direction, direction)
        alive = accept
    if steps:
        trail = torch.stack(steps, dim=3)  # [B, M, 2, S, 3]
        ok = torch.stack(accepted, dim=3)  # [B, M, 2, S]
        vertices = torch.cat([trail[:, :, 1].flip(2), seed_xyz[:, :, None], trail[:, :, 0]], dim=2)
        valid = torch.cat([ok[:, :, 1].flip(2), seed_ok[:, :, None], ok[:, :, 0]], dim=2)
    else:
        vertices, valid = seed_xyz[:, :, None], seed_ok[:, :, None]
    return Segments(vertices=torch.where(valid[..., None], vertices, torch.zeros_like(vertices)), valid=valid)


def _unbatch(segments: Segments) -> Segments:
    return Segments(vertices=segments.vertices[0], valid=segments.valid[0])


def trace_segments(
    state: HairState, config: SegmentConfig = SegmentConfig(), device: str | torch.device | None = None
) -> Segments:
    """Trace strand segments through the orientation field of one or a batch of states (numpy or torch).

    state [*B, X, Y, Z] -> Segments [*B, M, L, 3] float32 m on `device` (default: the state's device, CPU for
    numpy). A batch is traced together (the planner's predicted states).
    """
    if len(state.batch_shape) > 1:
        raise ConfigError(f"trace_segments: expected at most one batch dimension, received {state.batch_shape}")
    unbatched = not state.batch_shape
    if device is None:
        device = state.occupancy.device if state.is_torch else "cpu"
    state = state.to_torch(device)
    if unbatched:
        state = HairState(occupancy=state.occupancy[None], orientation=state.orientation[None], grid=state.grid)
    grid = state.grid
    field = _GridField(state, config.min_occupancy)
    seed_index, seed_ok = _seed_indices(state.occupancy.reshape(state.occupancy.shape[0], -1), config)  # [B, M]
    _, ny, nz = grid.shape
    ijk = torch.stack([seed_index // (ny * nz), (seed_index // nz) % ny, seed_index % nz], dim=-1)
    origin = torch.tensor(grid.origin_m, dtype=torch.float32, device=device)
    seed_xyz = origin + (ijk.to(torch.float32) + 0.5) * grid.voxel_m  # [B, M, 3]
    seed_dir = field.orientation[seed_index + field.offset[..., 0]]  # [B, M, 3]
    segments = _grow(seed_xyz, seed_dir, seed_ok, field, config)
    return _unbatch(segments) if unbatched else segments


def trace_point_segments(
    xyz: np.ndarray | torch.Tensor,
    dirs: np.ndarray | torch.Tensor,
    config: SegmentConfig = SegmentConfig(),
    valid: np.ndarray | torch.Tensor | None = None,
    device: str | torch.device | None = None,
) -> Segments:
    """Trace strand segments through the field of oriented point clouds (perception, point models, the 2K-point
    evaluation protocol): seeds are points, the field blends the points within `config.point_radius_m`.

    xyz, dirs [P, 3] or [B, P, 3] (dirs any length > 0, sign free); valid [B, P] bool marks real points when
    clouds are padded -> Segments [(B,) M, L, 3] float32 m.
    """
    if device is None:
        device = xyz.device if isinstance(xyz, torch.Tensor) else "cpu"
    xyz = torch.as_tensor(xyz, device=device).to(torch.float32)
    dirs = torch.as_tensor(dirs, device=device).to(torch.float32)
    unbatched = xyz.dim() == 2
    if unbatched:
        xyz, dirs = xyz[None], dirs[None]
    if xyz.dim() != 3 or xyz.shape[-1] != 3 or dirs.shape != xyz.shape or xyz.shape[1] < 1:
        raise ConfigError(
            f"trace_point_segments: expected xyz and dirs [B, P>=1, 3], received {tuple(xyz.shape)} and "
            f"{tuple(dirs.shape)}"
        )
    if valid is None:
        valid = torch.ones(xyz.shape[:2], dtype=torch.bool, device=device)
    else:
        valid = torch.as_tensor(valid, device=device)
        if valid.shape != xyz.shape[:2] or valid.dtype != torch.bool:
            raise ConfigError(
                f"trace_point_segments: expected valid bool {tuple(xyz.shape[:2])}, received "
                f"{valid.dtype} {tuple(valid.shape)}"
            )
    norm = dirs.norm(dim=-1, keepdim=True)
    if bool(((norm[..., 0] < 1e-9) & valid).any()):
        raise ConfigError("trace_point_segments: every direction must be non-zero, received a zero vector")
    dirs = dirs / norm.clamp_min(1e-9)
    field = _PointField(xyz, dirs, valid.to(torch.float32), config.point_radius_m)
    seed_index, seed_ok = _seed_indices(valid, config)  # [B, M]
    seed_xyz = torch.gather(xyz, 1, seed_index[..., None].expand(-1, -1, 3))
    own_dir = torch.gather(dirs, 1, seed_index[..., None].expand(-1, -1, 3))
    seed_dir, _ = field.sample(seed_xyz[:, :, None].expand(-1, -1, 2, -1), own_dir[:, :, None].expand(-1, -1, 2, -1))
    segments = _grow(seed_xyz, seed_dir[:, :, 0], seed_ok, field, config)
    return _unbatch(segments) if unbatched else segments
