"""Motion encoding: a combing stroke as a time-indexed volumetric distance map aligned with the state grid.

Paper, "Dynamics: Action-conditioned State Editing" and appendix "Method Implementation": the motion is sampled
into K = 16 uniformly spaced key tool poses; for each, the shortest distance from every voxel centre to the
tool's centre line; voxels outside a central cylinder (the centre line, contact radius 3 voxels) are discarded.
Result: [X, Y, Z, K, 2] with (distance, validity) in the last dimension.

Conventions chosen here:
- Key poses: `Stroke.resample(K)`, uniform in time. The centre line of pose k runs from the tip to
  tip + axis * tool length (the flange end, `TOOL_LENGTH_M`).
- Cylinder: a voxel centre is valid when its projection on the centre line falls within the line (tip to
  flange, ends included) and its distance from the line is at most the contact radius (boundary included).
  Inside it the distance to the line segment equals that perpendicular distance.
- Distance channel: distance in voxels divided by the contact radius, so it lies in [0, 1] where valid
  (0 on the centre line, 1 on the cylinder wall), whatever the voxel size. Invalid ("discarded") voxels hold 0
  in both channels.

Computation (`motion_map_from_poses`, torch, batched over motions): only voxels near each centre line are
visited. The line is sampled every contact radius; every voxel centre within sqrt(R^2 + (R/2)^2) voxels of a
sample (a W^3 window, W = 7 for R = 3) is a candidate, which covers the cylinder; candidates are tested exactly
and scattered into a zero map (out-of-cylinder candidates go to a discarded slot; voxels reached from two
samples get the same value twice). Work is B * K * (samples per line) * W^3, about 4K candidates per pose for
the 16 cm tool, independent of the grid size. The dense output dominates memory: 64 MiB per motion on the
64 x 64 x 128 grid with K = 16 in float32 (3 GiB for the planner's 48; pass dtype=torch.float16 to halve it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from hairbot.errors import ConfigError
from hairbot.state.grid import GridConfig
from hairbot.stroke import TOOL_LENGTH_M, Stroke

KEY_POSES = 16
"""K, key tool poses per motion (paper: up to 16)."""
CONTACT_RADIUS_VOXELS = 3.0
"""Radius of the contact cylinder around the tool's centre line, voxels (paper: 3)."""


@dataclass(kw_only=True, frozen=True)
class MotionConfig:
    """How a stroke becomes a motion map."""

    num_poses: int = KEY_POSES
    """K, key poses sampled uniformly in time along the stroke."""
    contact_radius_voxels: float = CONTACT_RADIUS_VOXELS
    """Cylinder radius around the centre line, voxels; the distance channel is divided by it."""
    tool_length_m: float = TOOL_LENGTH_M
    """Length of the centre line from the tip toward the flange, m."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if self.num_poses < 1:
            raise ConfigError(f"MotionConfig.num_poses: expected >= 1, received {self.num_poses}")
        if not (math.isfinite(self.contact_radius_voxels) and self.contact_radius_voxels > 0):
            raise ConfigError(
                "MotionConfig.contact_radius_voxels: expected a finite value > 0, received "
                f"{self.contact_radius_voxels}"
            )
        if not (math.isfinite(self.tool_length_m) and self.tool_length_m > 0):
            raise ConfigError(
                f"MotionConfig.tool_length_m: expected a finite value > 0 m, received {self.tool_length_m}"
            )


def key_poses(stroke: Stroke, num_poses: int = KEY_POSES) -> tuple[np.ndarray, np.ndarray]:
    """K poses uniform in time: (tips [K, 3] m, axes [K, 3] unit tip -> flange)."""
    key = stroke.resample(num_poses)
    return key.tips, key.axes


def motion_map(
    strokes: Stroke | Sequence[Stroke],
    grid: GridConfig = GridConfig(),
    config: MotionConfig = MotionConfig(),
    device: str | torch.device = "cpu",
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Motion map of one stroke [X, Y, Z, K, 2], or of a sequence of strokes [B, X, Y, Z, K, 2]."""
    single = isinstance(strokes, Stroke)
    batch = [strokes] if single else list(strokes)
    if not batch:
        raise ConfigError("motion_map: expected at least one stroke, received none")
    poses = [key_poses(s, config.num_poses) for s in batch]
    tips = torch.tensor(np.stack([p[0] for p in poses]), dtype=torch.float32, device=device)
    axes = torch.tensor(np.stack([p[1] for p in poses]), dtype=torch.float32, device=device)
    out = motion_map_from_poses(tips, axes, grid, config, dtype=dtype)
    return out[0] if single else out


def motion_map_from_poses(
    tips: torch.Tensor,
    axes: torch.Tensor,
    grid: GridConfig = GridConfig(),
    config: MotionConfig = MotionConfig(),
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """Motion maps from key poses already sampled (the planner's tensors), on the poses' device.

    tips [B, K, 3] m, axes [B, K, 3] (normalised here), head frame -> [B, X, Y, Z, K, 2] (distance / contact
    radius, validity), see the module docstring.
    """
    if tips.dim() != 3 or tips.shape[-1] != 3 or axes.shape != tips.shape:
        raise ConfigError(
            f"motion_map_from_poses: expected tips and axes [B, K, 3], received {tuple(tips.shape)} and "
            f"{tuple(axes.shape)}"
        )
    device = tips.device
    batch, poses = tips.shape[:2]
    radius = float(config.contact_radius_voxels)
    length = config.tool_length_m / grid.voxel_m  # centre line length, voxels
    tips = tips.to(torch.float32)
    axes = axes.to(torch.float32)
    axes = axes / axes.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    start = grid.world_to_grid(tips)  # [B, K, 3] voxel coordinates
    line = axes * length  # [B, K, 3] start -> end, voxels
    # Samples along the line, at most `radius` apart; the window around each covers the cylinder.
    samples = math.ceil(length / radius) + 1
    reach = math.sqrt(radius**2 + (0.5 * length / (samples - 1)) ** 2)
    width = math.floor(2.0 * reach) + 1
    frac = torch.linspace(0.0, 1.0, samples, device=device)
    centre = start[:, :, None, :] + frac[:, None] * line[:, :, None, :]  # [B, K, S, 3]
    low = torch.ceil(centre - reach - 0.5).long()  # [B, K, S, 3], lowest candidate index per axis
    steps = torch.arange(width, device=device)
    offset = torch.stack(torch.meshgrid(steps, steps, steps, indexing="ij"), dim=-1).reshape(-1, 3)  # [W^3, 3]
    index = low[:, :, :, None, :] + offset  # [B, K, S, W^3, 3]
    shape = torch.tensor(grid.shape, device=device)
    inside = ((index >= 0) & (index < shape)).all(-1)
    rel = index.to(torch.float32) + 0.5 - start[:, :, None, None, :]  # centre - start, voxels
    line_c = line[:, :, None, None, :]
    along = (rel * line_c).sum(-1) / (length * length)  # [B, K, S, W^3], 0 at the tip, 1 at the flange
    perp = (rel - along[..., None] * line_c).norm(dim=-1)
    valid = inside & (along >= 0.0) & (along <= 1.0) & (perp <= radius)
    # Flat index into [B, V, K, 2]; out-of-cylinder candidates write the discarded slot past the end.
    voxel = grid.flat_index(torch.minimum(index.clamp_min(0), shape - 1))
    b = torch.arange(batch, device=device).view(batch, 1, 1, 1)
    k = torch.arange(poses, device=device).view(1, poses, 1, 1)
    total = batch * grid.num_voxels * poses * 2
    target = torch.where(valid, ((b * grid.num_voxels + voxel) * poses + k) * 2, total)
    out = torch.zeros(total + 2, dtype=dtype, device=device)
    out[target.reshape(-1)] = (perp / radius).to(dtype).reshape(-1)
    out[(target + 1).reshape(-1)] = torch.ones((), dtype=dtype, device=device)
    return out[:total].view(batch, *grid.shape, poses, 2)


def distance_to_tool_path(
    points: np.ndarray,
    stroke: Stroke,
    num_poses: int = 64,
    tool_length_m: float = TOOL_LENGTH_M,
    device: str | torch.device = "cpu",
) -> np.ndarray:
    """Distance from points to the region the tool's centre line sweeps: the minimum over `num_poses` poses
    uniform in time of the distance to that pose's centre line segment. points [P, 3] m -> [P] m (float64,
    computed on `device`).

    Expanded into matrix products over (point, pose) pairs, |p - a - t s|^2 = |p|^2 - 2 p.a + |a|^2
    - 2 t (p - a).s + t^2 |s|^2: the dataset filters ask this of every strand vertex of a transition."""
    tips, axes = key_poses(stroke, num_poses)
    return distance_to_tool_poses(points, tips, axes, tool_length_m, device)


def distance_to_tool_poses(
    points: np.ndarray,
    tips: np.ndarray,
    axes: np.ndarray,
    tool_length_m: float = TOOL_LENGTH_M,
    device: str | torch.device = "cpu",
) -> np.ndarray:
    """Distance from points [P, 3] to the nearest of the tool's centre line segments at the poses (tips [K, 3],
    unit axes [K, 3]), m -> [P] (float64; see `distance_to_tool_path`)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[-1] != 3:
        raise ConfigError(f"distance to the tool: expected points [P, 3], received shape {p.shape}")
    as_tensor = lambda a: torch.as_tensor(a, dtype=torch.float64, device=device)  # noqa: E731
    tip, seg, q = as_tensor(tips), as_tensor(axes * tool_length_m), as_tensor(p)  # [K, 3], [K, 3], [P, 3]
    tip_seg, tip_tip, seg_seg = (tip * seg).sum(1), (tip * tip).sum(1), (seg * seg).sum(1)
    best2 = torch.empty(len(q), dtype=torch.float64, device=q.device)
    step = max(1, (1 << 18) // len(tip))  # points per chunk: ~256K point-pose pairs at a time
    for lo in range(0, len(q), step):
        c = q[lo : lo + step]
        along = c @ seg.T - tip_seg  # (p - a).s  [C, K]
        t = (along / seg_seg).clamp(0.0, 1.0)
        d2 = (c * c).sum(1)[:, None] - 2.0 * (c @ tip.T) + tip_tip - t * (2.0 * along - t * seg_seg)
        best2[lo : lo + step] = d2.min(dim=1).values
    return best2.clamp_min(0.0).sqrt().cpu().numpy()
