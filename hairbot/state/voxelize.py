"""Oriented points (or strands) -> `HairState`: occupancy and structure-tensor orientation per voxel.

Paper, appendix "Data Processing": dense oriented points from the strands, down-sampled to 50K, voxelized into
the 64 x 64 x 128 grid. A voxel is occupied when any point falls in it. Its orientation is the principal
eigenvector of the structure tensor T = sum_i t_i t_i^T over the unit tangents t_i of its points (the average
of a set of lines; averaging raw vectors would cancel t and -t), stored with the canonical sign of
`hairbot.state.grid`. Every point weighs the same. Points outside the grid box are dropped.

Two implementations with the same answers: `voxelize_points` (numpy, float64, one state, `numpy.linalg.eigh`:
the reference) and `voxelize_points_torch` (torch, batched [B, P, 3], scatter-add of the six tensor entries and
a closed-form principal axis of each occupied voxel's tensor, `principal_axis`, on any device). Not
`torch.linalg.eigh`: on CUDA its batched solver asks for workspace growing with the batch or fails inside
cuSOLVER.
"""

from __future__ import annotations

import numpy as np
import torch

from hairbot.errors import ConfigError
from hairbot.state.grid import GridConfig, HairState, canonical_sign
from hairbot.state.points import DENSE_SPACING_M, VOXEL_POINTS, Seed, sample_strand_points, strands_to_points

# Upper-triangle entries of the symmetric 3x3 structure tensor, in the order they are accumulated.
_ROWS = (0, 0, 0, 1, 1, 2)
_COLS = (0, 1, 2, 1, 2, 2)


def _unit_directions(dirs: np.ndarray | torch.Tensor, where: str) -> np.ndarray | torch.Tensor:
    if isinstance(dirs, torch.Tensor):
        norm = dirs.norm(dim=-1, keepdim=True)
        if bool((norm < 1e-9).any()):
            raise ConfigError(f"{where}: every direction must be non-zero, received a zero vector")
        return dirs / norm
    norm = np.linalg.norm(dirs, axis=-1, keepdims=True)
    if (norm < 1e-9).any():
        raise ConfigError(f"{where}: every direction must be non-zero, received a zero vector")
    return dirs / norm


def voxelize_points(xyz: np.ndarray, dirs: np.ndarray, grid: GridConfig = GridConfig()) -> HairState:
    """One oriented point cloud -> numpy `HairState`. xyz [P, 3] m, dirs [P, 3] (any length > 0, sign free)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    dirs = np.asarray(dirs, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[-1] != 3 or dirs.shape != xyz.shape:
        raise ConfigError(f"voxelize_points: expected xyz and dirs [P, 3], received {xyz.shape} and {dirs.shape}")
    idx, inside = grid.world_to_index(xyz)
    flat = grid.flat_index(idx[inside])  # [P_in]
    t = _unit_directions(dirs[inside], "voxelize_points")
    voxels, slot = np.unique(flat, return_inverse=True)  # occupied voxels [U], voxel slot of each point
    tensor = np.zeros((len(voxels), 3, 3))
    for r, c in zip(_ROWS, _COLS):
        entry = np.bincount(slot, weights=t[:, r] * t[:, c], minlength=len(voxels))
        tensor[:, r, c] = entry
        tensor[:, c, r] = entry
    principal = np.linalg.eigh(tensor)[1][..., -1] if len(voxels) else np.zeros((0, 3))  # [U, 3]
    occupancy = np.zeros(grid.num_voxels, dtype=bool)
    occupancy[voxels] = True
    orientation = np.zeros((grid.num_voxels, 3), dtype=np.float32)
    orientation[voxels] = canonical_sign(principal)
    return HairState(
        occupancy=occupancy.reshape(grid.shape), orientation=orientation.reshape(*grid.shape, 3), grid=grid
    )


def principal_axis(tensor: torch.Tensor) -> torch.Tensor:
    """Unit eigenvector of the largest eigenvalue of symmetric 3x3 matrices [..., 3, 3] (float64 advised).

    Closed form: the largest eigenvalue by the trigonometric solution of the characteristic cubic, then the
    eigenvector as the longest cross product of two rows of (A - lambda I), whose rows span the plane
    orthogonal to it. Where the top two eigenvalues coincide (rows all parallel to the third eigenvector)
    any unit vector orthogonal to the rows is returned; for A = c I, the x axis.
    """
    eye = torch.eye(3, dtype=tensor.dtype, device=tensor.device)
    q = tensor.diagonal(dim1=-2, dim2=-1).sum(-1) / 3.0
    b = tensor - q[..., None, None] * eye
    p = (b.square().sum((-2, -1)) / 6.0).sqrt()
    safe_p = torch.where(p > 0, p, torch.ones_like(p))
    r = (torch.linalg.det(b / safe_p[..., None, None]) / 2.0).clamp(-1.0, 1.0)
    largest = q + 2.0 * p * torch.cos(torch.acos(r) / 3.0)
    m = tensor - largest[..., None, None] * eye
    rows = m.unbind(-2)
    crosses = torch.stack(
        [
            torch.linalg.cross(rows[0], rows[1]),
            torch.linalg.cross(rows[0], rows[2]),
            torch.linalg.cross(rows[1], rows[2]),
        ],
        dim=-2,
    )  # [..., 3, 3]
    norms = crosses.norm(dim=-1)
    best = norms.argmax(-1, keepdim=True)
    axis = crosses.gather(-2, best[..., None].expand(*best.shape, 3)).squeeze(-2)
    axis_norm = norms.gather(-1, best).squeeze(-1)
    # Degenerate top pair: the rows are parallel to the remaining eigenvector; any orthogonal unit vector.
    row_norms = m.norm(dim=-1)
    longest = m.gather(-2, row_norms.argmax(-1, keepdim=True)[..., None].expand(*row_norms.shape[:-1], 1, 3))
    longest = longest.squeeze(-2)
    helper = torch.where(
        (longest[..., :1].abs() < 0.9 * longest.norm(dim=-1, keepdim=True)),
        eye[0].expand_as(longest),
        eye[1].expand_as(longest),
    )
    orthogonal = torch.linalg.cross(longest, helper)
    scale = m.square().sum((-2, -1))
    degenerate = axis_norm.square() <= 1e-20 * scale.square()
    axis = torch.where(degenerate[..., None], orthogonal, axis)
    isotropic = scale <= 1e-24 * tensor.square().sum((-2, -1)).clamp_min(1e-300)
    axis = torch.where(isotropic[..., None], eye[0].expand_as(axis), axis)
    return axis / axis.norm(dim=-1, keepdim=True)


def voxelize_points_torch(
    xyz: torch.Tensor | np.ndarray,
    dirs: torch.Tensor | np.ndarray,
    grid: GridConfig = GridConfig(),
    valid: torch.Tensor | np.ndarray | None = None,
    device: str | torch.device | None = None,
) -> HairState:
    """Batched oriented point clouds -> torch `HairState`.

    xyz, dirs [B, P, 3] (or [P, 3] for one state, which returns an unbatched state); valid [B, P] bool marks
    the points to use (padding of clouds of different sizes); device defaults to that of xyz.
    Accumulates in float64 (exact agreement with `voxelize_points`), so the device must support float64.
    """
    device = torch.device(device) if device is not None else (xyz.device if isinstance(xyz, torch.Tensor) else "cpu")
    xyz = torch.as_tensor(xyz, device=device).to(torch.float64)
    dirs = torch.as_tensor(dirs, device=device).to(torch.float64)
    unbatched = xyz.dim() == 2
    if unbatched:
        xyz, dirs = xyz[None], dirs[None]
    if xyz.dim() != 3 or xyz.shape[-1] != 3 or dirs.shape != xyz.shape:
        raise ConfigError(
            f"voxelize_points_torch: expected xyz and dirs [B, P, 3], received {tuple(xyz.shape)} and "
            f"{tuple(dirs.shape)}"
        )
    batch, count = xyz.shape[:2]
    keep = torch.ones(batch, count, dtype=torch.bool, device=device)
    if valid is not None:
        valid = torch.as_tensor(valid, device=device)
        if valid.shape != (batch, count) or valid.dtype != torch.bool:
            raise ConfigError(
                f"voxelize_points_torch: expected valid bool [{batch}, {count}], received "
                f"{valid.dtype} {tuple(valid.shape)}"
            )
        keep = keep & valid
    idx, inside = grid.world_to_index(xyz)
    keep = keep & inside
    t = _unit_directions(torch.where(keep[..., None], dirs, torch.ones_like(dirs)), "voxelize_points_torch")
    num = grid.num_voxels
    batch_offset = torch.arange(batch, device=device)[:, None] * num
    # Dropped points go to one extra slot past the end, so the scatter has a static shape.
    flat = torch.where(keep, grid.flat_index(idx) + batch_offset, batch * num).reshape(-1)  # [B*P]
    entries = torch.stack([t[..., r] * t[..., c] for r, c in zip(_ROWS, _COLS)], dim=-1).reshape(-1, 6)
    acc = torch.zeros(batch * num + 1, 6, dtype=torch.float64, device=device).index_add_(0, flat, entries)
    hits = torch.zeros(batch * num + 1, dtype=torch.int64, device=device).index_add_(0, flat, torch.ones_like(flat))
    occupied = hits[:-1] > 0  # [B*V]
    sel = occupied.nonzero().squeeze(-1)  # [U]
    e = acc[sel]  # [U, 6]
    tensor = torch.stack(
        [e[:, [0, 1, 2]], e[:, [1, 3, 4]], e[:, [2, 4, 5]]], dim=-2
    )  # [U, 3, 3], rows (xx xy xz) (xy yy yz) (xz yz zz)
    principal = principal_axis(tensor)  # [U, 3]
    orientation = torch.zeros(batch * num, 3, dtype=torch.float32, device=device)
    orientation[sel] = canonical_sign(principal).to(torch.float32)
    occ = occupied.reshape(batch, *grid.shape)
    ori = orientation.reshape(batch, *grid.shape, 3)
    if unbatched:
        occ, ori = occ[0], ori[0]
    return HairState(occupancy=occ, orientation=ori, grid=grid)


def voxelize_strands(
    positions: np.ndarray,
    grid: GridConfig = GridConfig(),
    num_points: int | None = VOXEL_POINTS,
    spacing_m: float = DENSE_SPACING_M,
    seed: Seed = 0,
) -> HairState:
    """Strands [S, N, 3] m -> numpy `HairState`, the paper's pipeline: densify (`strands_to_points`), down-sample
    to `num_points` (None: keep all), voxelize."""
    if num_points is None:
        xyz, dirs = strands_to_points(positions, spacing_m)
    else:
        xyz, dirs = sample_strand_points(positions, num_points, seed, spacing_m)
    return voxelize_points(xyz, dirs, grid)
