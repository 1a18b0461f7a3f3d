"""The volumetric hair state: an occupancy grid with a 3D orientation field, fixed in the head frame.

Paper, "State Representation": s = (occ, ori), occ in {0,1}^V0, ori in [0,1]^(V0 x 3), V0 = 64 x 64 x 128
voxels of about 5 mm. Here `HairState.orientation` holds unit vectors with a canonical sign (below);
`orientation_to_unit_cube` gives the paper's [0,1]^3 encoding and `orientation_from_unit_cube` inverts it.

Grid box (`GridConfig` defaults): 64 x 64 x 128 voxels of 5.25 mm, min corner (-0.168, -0.184, -0.50) m, so it
spans x in [-0.168, 0.168], y in [-0.184, 0.152], z in [-0.50, 0.172] m (head frame). The mannequin occupies
x in [-0.093, 0.093], y in [-0.114, 0.125], z in [-0.183, 0.117]; the box holds every vertex of all 17
procedural hairstyles. At 5 mm a 64 x 64 x 128 box (32 x 32 x 64 cm) cannot: the paper's "about 5 mm" voxel
is taken as 5.25 mm so that it can.
Voxel (i, j, k) covers origin + [i, i+1) x [j, j+1) x [k, k+1) voxels; its centre is origin + (idx + 0.5) * voxel.

Orientation is a line, not an arrow (v and -v are the same). Canonical sign, applied everywhere a unit
orientation is stored: z >= 0; where z == 0, y >= 0; where z == y == 0, x >= 0 (`canonical_sign`). Hanging hair
(mostly along z) sits far from the sign flip at the z = 0 equator. Unoccupied voxels hold the zero vector.

Arrays are numpy or torch; a state may carry leading batch dimensions: occupancy [*B, X, Y, Z] bool,
orientation [*B, X, Y, Z, 3] float32.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hairbot.errors import ConfigError, HairFileError
from hairbot.files import atomic_write

Array = np.ndarray | torch.Tensor

FILE_FORMAT = "hairbot.HairState"
"""Value of the `format` entry of a state file."""
FILE_VERSION = 1
"""Version of the state file layout (see `HairState.save`)."""


@dataclass(kw_only=True, frozen=True)
class GridConfig:
    """An axis-aligned voxel grid fixed in the head frame (z the long axis)."""

    shape: tuple[int, int, int] = (64, 64, 128)
    """Voxels along x, y, z."""
    voxel_m: float = 0.00525
    """Edge length of a (cubic) voxel, m."""
    origin_m: tuple[float, float, float] = (-0.168, -0.184, -0.50)
    """Head-frame position of the grid's min corner (the outer corner of voxel [0, 0, 0]), m."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        object.__setattr__(self, "origin_m", tuple(float(o) for o in self.origin_m))
        object.__setattr__(self, "voxel_m", float(self.voxel_m))
        self.validate()

    def validate(self) -> None:
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ConfigError(f"GridConfig.shape: expected 3 positive ints, received {self.shape}")
        if not (np.isfinite(self.voxel_m) and self.voxel_m > 0):
            raise ConfigError(f"GridConfig.voxel_m: expected a finite value > 0 m, received {self.voxel_m}")
        if len(self.origin_m) != 3 or not np.isfinite(self.origin_m).all():
            raise ConfigError(f"GridConfig.origin_m: expected 3 finite numbers, received {self.origin_m}")

    @property
    def num_voxels(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def upper_m(self) -> np.ndarray:
        """[3] m, the grid's max corner."""
        return np.asarray(self.origin_m) + np.asarray(self.shape) * self.voxel_m

    def centers(self) -> np.ndarray:
        """Voxel centres, [X, Y, Z, 3] float64 m."""
        axes = [self.origin_m[i] + (np.arange(self.shape[i]) + 0.5) * self.voxel_m for i in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def world_to_grid(self, points: Array) -> Array:
        """Continuous voxel coordinates: (p - origin) / voxel; voxel i spans [i, i+1), centre i + 0.5. [..., 3]."""
        if isinstance(points, torch.Tensor):
            origin = torch.tensor(self.origin_m, dtype=points.dtype, device=points.device)
        else:
            points = np.asarray(points, dtype=np.float64)
            origin = np.asarray(self.origin_m)
        return (points - origin) / self.voxel_m

    def world_to_index(self, points: Array) -> tuple[Array, Array]:
        """Index of the voxel holding each point and whether it lies inside the grid.

        points [..., 3] m -> (index [..., 3] int64, clamped into the grid; inside [...] bool).
        """
        g = self.world_to_grid(points)
        upper = self.shape
        if isinstance(g, torch.Tensor):
            idx = torch.floor(g).long()
            hi = torch.tensor(upper, device=g.device) - 1
            inside = ((idx >= 0) & (idx <= hi)).all(dim=-1)
            return torch.minimum(idx.clamp_min(0), hi), inside
        idx = np.floor(g).astype(np.int64)
        hi = np.asarray(upper) - 1
        inside = ((idx >= 0) & (idx <= hi)).all(axis=-1)
        return np.clip(idx, 0, hi), inside

    def flat_index(self, index: Array) -> Array:
        """Row-major flat voxel index of [..., 3] int indices -> [...]."""
        _, ny, nz = self.shape
        return (index[..., 0] * ny + index[..., 1]) * nz + index[..., 2]


def canonical_sign(v: Array) -> Array:
    """Flip line orientations to the canonical hemisphere: z > 0, else y > 0, else x >= 0. [..., 3] -> [..., 3]."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    flip = (z < 0) | ((z == 0) & (y < 0)) | ((z == 0) & (y == 0) & (x < 0))
    if isinstance(v, torch.Tensor):
        return torch.where(flip[..., None], -v, v)
    return np.where(flip[..., None], -v, v)


def orientation_to_unit_cube(orientation: Array) -> Array:
    """The paper's ori in [0,1]^3: (v + 1) / 2 of the canonical unit vector (zero vectors map to 0.5)."""
    return (canonical_sign(orientation) + 1.0) * 0.5


def orientation_from_unit_cube(encoded: Array, occupancy: Array | None = None) -> Array:
    """Inverse of `orientation_to_unit_cube`: 2c - 1, renormalised and re-signed (network outputs need both);
    where `occupancy` is given, unoccupied voxels get the zero vector. [..., 3] -> [..., 3]."""
    v = encoded * 2.0 - 1.0
    if isinstance(v, torch.Tensor):
        v = v / v.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        v = canonical_sign(v)
        return v if occupancy is None else v * occupancy[..., None].to(v.dtype)
    v = np.asarray(v, dtype=np.float32)
    v = canonical_sign(v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12))
    return v if occupancy is None else v * np.asarray(occupancy)[..., None]


@dataclass(kw_only=True, frozen=True, eq=False)
class HairState:
    """Occupancy and orientation on a `GridConfig` grid, numpy or torch, with optional leading batch dims."""

    occupancy: Array
    """[*B, X, Y, Z] bool, true where hair passes through the voxel."""
    orientation: Array
    """[*B, X, Y, Z, 3] float32, unit line direction with canonical sign where occupied, 0 elsewhere."""
    grid: GridConfig = field(default_factory=GridConfig)
    """The grid both arrays live on."""

    def __post_init__(self) -> None:
        occ, ori = self.occupancy, self.orientation
        if isinstance(occ, torch.Tensor) != isinstance(ori, torch.Tensor):
            raise ConfigError(
                f"HairState: occupancy and orientation must both be numpy or both torch, received "
                f"{type(occ).__name__} and {type(ori).__name__}"
            )
        shape = tuple(occ.shape)
        if shape[-3:] != self.grid.shape or tuple(ori.shape) != shape + (3,):
            raise ConfigError(
                f"HairState: expected occupancy [*B, {', '.join(map(str, self.grid.shape))}] and orientation "
                f"[*B, ..., 3] on the grid, received {shape} and {tuple(ori.shape)}"
            )
        if occ.dtype not in (np.bool_, torch.bool):
            raise ConfigError(f"HairState: occupancy must be bool, received {occ.dtype}")
        if ori.dtype not in (np.float32, torch.float32):
            raise ConfigError(f"HairState: orientation must be float32, received {ori.dtype}")

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.occupancy.shape[:-3])

    @property
    def is_torch(self) -> bool:
        return isinstance(self.occupancy, torch.Tensor)

    def to_torch(self, device: str | torch.device = "cpu") -> "HairState":
        return HairState(
            occupancy=torch.as_tensor(self.occupancy, device=device),
            orientation=torch.as_tensor(self.orientation, device=device),
            grid=self.grid,
        )

    def to_numpy(self) -> "HairState":
        if not self.is_torch:
            return self
        return HairState(
            occupancy=self.occupancy.detach().cpu().numpy(),
            orientation=self.orientation.detach().cpu().numpy(),
            grid=self.grid,
        )

    def __getitem__(self, index: int | slice) -> "HairState":
        """Index the leading batch dimension."""
        if not self.batch_shape:
            raise ConfigError("HairState: cannot index an unbatched state (batch_shape is ())")
        return HairState(occupancy=self.occupancy[index], orientation=self.orientation[index], grid=self.grid)

    @staticmethod
    def stack(states: Sequence["HairState"]) -> "HairState":
        """Stack states of one grid (all numpy or all torch) along a new leading batch dimension."""
        if not states:
            raise ConfigError("HairState.stack: expected at least one state, received none")
        grid = states[0].grid
        for i, s in enumerate(states):
            if s.grid != grid:
                raise ConfigError(f"HairState.stack: state {i} is on {s.grid}, expected {grid}")
        if states[0].is_torch:
            occ = torch.stack([s.occupancy for s in states])
            ori = torch.stack([s.orientation for s in states])
        else:
            occ = np.stack([s.occupancy for s in states])
            ori = np.stack([s.orientation for s in states])
        return HairState(occupancy=occ, orientation=ori, grid=grid)

    def encoded_orientation(self) -> Array:
        """The paper's ori in [0,1]^(V0 x 3) (`orientation_to_unit_cube`), 0 where unoccupied."""
        enc = orientation_to_unit_cube(self.orientation)
        if self.is_torch:
            return enc * self.occupancy[..., None].to(enc.dtype)
        return enc * self.occupancy[..., None]

    def save(self, path: str | Path) -> None:
        """Write a compressed `.npz` atomically (temporary file in the same folder, then rename).

        Layout (version 1): format, version, grid_shape [3], voxel_m, origin_m [3], batch_shape [nb],
        occupancy [*B, X, Y, Z] bool, orientation_occupied [n, 3] float32 = orientation[occupancy] in C order.
        """
        state = self.to_numpy()
        atomic_write(
            path,
            lambda f: np.savez_compressed(
                f,
                format=np.array(FILE_FORMAT),
                version=np.int64(FILE_VERSION),
                grid_shape=np.asarray(self.grid.shape, dtype=np.int64),
                voxel_m=np.float64(self.grid.voxel_m),
                origin_m=np.asarray(self.grid.origin_m, dtype=np.float64),
                batch_shape=np.asarray(self.batch_shape, dtype=np.int64),
                occupancy=state.occupancy,
                orientation_occupied=state.orientation[state.occupancy],
            ),
        )

    @classmethod
    def load(cls, path: str | Path, grid: GridConfig | None = None) -> "HairState":
        """Read a file written by `save` (numpy arrays). With `grid`, the file's grid must equal it.

        Raises HairFileError when the file is missing, corrupt, of another format or version, internally
        inconsistent, holds non-unit or non-finite orientations, or lies on another grid than `grid`.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise HairFileError(path, "no such state file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise HairFileError(path, f"not a readable .npz file ({type(exc).__name__}: {exc})") from None
        return cls._from_file_data(data, path, grid)

    @classmethod
    def _from_file_data(cls, data: dict, path: Path, grid: GridConfig | None) -> "HairState":
        if "format" not in data:
            raise HairFileError(path, f"expected a '{FILE_FORMAT}' file, found entries {sorted(data)}")
        if str(data["format"]) != FILE_FORMAT:
            raise HairFileError(path, f"expected format '{FILE_FORMAT}', found '{data['format']}'")
        needed = ("version", "grid_shape", "voxel_m", "origin_m", "batch_shape", "occupancy", "orientation_occupied")
        missing = [k for k in needed if k not in data]
        if missing:
            raise HairFileError(path, f"missing entries {missing}")
        if int(data["version"]) != FILE_VERSION:
            raise HairFileError(path, f"expected version {FILE_VERSION}, found {int(data['version'])}")
        try:
            file_grid = GridConfig(
                shape=tuple(int(s) for s in data["grid_shape"]),
                voxel_m=float(data["voxel_m"]),
                origin_m=tuple(float(o) for o in data["origin_m"]),
            )
        except (ConfigError, TypeError, ValueError) as exc:
            raise HairFileError(path, f"invalid grid ({exc})") from None
        if grid is not None and file_grid != grid:
            raise HairFileError(path, f"state is on {file_grid}, expected {grid}")
        occ = data["occupancy"]
        expected = tuple(int(b) for b in data["batch_shape"]) + file_grid.shape
        if occ.dtype != np.bool_ or occ.shape != expected:
            raise HairFileError(path, f"occupancy: expected bool {expected}, found {occ.dtype} {occ.shape}")
        values = data["orientation_occupied"]
        count = int(occ.sum())
        if values.dtype != np.float32 or values.shape != (count, 3):
            raise HairFileError(
                path, f"orientation_occupied: expected float32 ({count}, 3), found {values.dtype} {values.shape}"
            )
        if not np.isfinite(values).all():
            raise HairFileError(path, "orientation holds non-finite values")
        norms = np.linalg.norm(values, axis=-1)
        if count and np.abs(norms - 1.0).max() > 1e-3:
            raise HairFileError(
                path,
                f"orientation must be unit where occupied, found norms up to "
                f"{np.abs(norms - 1.0).max():.3g} away from 1",
            )
        ori = np.zeros(occ.shape + (3,), dtype=np.float32)
        ori[occ] = values
        return cls(occupancy=occ, orientation=ori, grid=file_grid)
