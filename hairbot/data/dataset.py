"""torch Datasets over a combing dataset folder: transitions (state, motion map, next state) and single states.

Both read straight from the zarr shards (one chunk per state and array; nothing is loaded up front but the
small index columns) and open them lazily in each process, so they work in DataLoader workers (zarr resets its
I/O threads after a fork). Items are dicts of tensors, collated by the default collate:

    TransitionDataset[i]: occupancy [X, Y, Z] bool, orientation [X, Y, Z, 3] f32 (unit, canonical sign, 0 where
        empty), next_occupancy, next_orientation, key_tips [K, 3] f32 m, key_axes [K, 3] f32 (K = motion
        config's num_poses, uniform in time over the sub-motion, from the stored per-step tool track),
        motion [X, Y, Z, K, 2] (`hairbot.state.motion_map_from_poses`, computed on the fly; left out with
        motion_map=False, e.g. to compute it batched on the GPU from key_tips/key_axes), duration_s f32,
        index int, style str; with strands=True also strands and next_strands [S, N, 3] f32 m.
    StateDataset[i]: occupancy, orientation, index, style (+ strands). Every valid recorded state; the rest
        state of a style appears once (every shard of the style stores it as row 0).

Order: manifest unit order, then row order. Shuffle with `make_loader` (a `DistributedSampler`, also for one
process: the order is a function of (seed, epoch) only, and ranks see disjoint parts).
Errors: a shard the selection needs that is missing, corrupt or unreadable raises `DatasetError` naming it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from hairbot.data.store import DatasetError, Shard, complete_shards, read_manifest, shard_path
from hairbot.errors import ConfigError
from hairbot.hair.styles import style_split
from hairbot.state.grid import GridConfig, canonical_sign
from hairbot.state.motion import MotionConfig, motion_map_from_poses
from hairbot.stroke import ToolTrack

Split = Literal["train", "unseen", "all"]


def dataset_grid(config: Mapping) -> GridConfig:
    """The voxel grid of a dataset's states, from its manifest's config (`read_manifest(root)["config"]`)."""
    return GridConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in config["grid"].items()})


class _ShardSet:
    """The shards of a selection: index columns read once, zarr groups opened lazily per process."""

    def __init__(self, root: str | Path, split: Split, styles: Sequence[str] | None):
        if split not in ("train", "unseen", "all"):
            raise ConfigError(f"split: expected 'train', 'unseen' or 'all', received {split!r}")
        self.root = Path(root)
        manifest = read_manifest(self.root)
        self.config = manifest["config"]
        self.grid = dataset_grid(self.config)
        known = tuple(self.config["styles"])
        if styles is not None:
            unknown = sorted(set(styles) - set(known))
            if unknown:
                raise ConfigError(f"styles: {unknown} are not in the dataset {self.root}; it holds {list(known)}")
        chosen = [s for s in known if (styles is None or s in styles) and (split == "all" or style_split(s) == split)]
        present = complete_shards(self.root)
        names = [u for u in manifest["units"] if u.rsplit("-", 1)[0] in chosen]
        for name in names:
            if name not in present:
                raise DatasetError(
                    shard_path(self.root, name),
                    "shard missing (generation incomplete: rerun `hairbot data generate` with the same arguments)",
                )
        self.paths = [present[n] for n in names]
        self.styles = [n.rsplit("-", 1)[0] for n in names]
        self._pid = -1
        self._open: dict[int, Shard] = {}

    def __len__(self) -> int:
        return len(self.paths)

    def shard(self, k: int) -> Shard:
        if self._pid != os.getpid():  # a forked worker: reopen
            self._pid, self._open = os.getpid(), {}
        if k not in self._open:
            self._open[k] = Shard(self.paths[k])
        return self._open[k]

    def state(self, k: int, row: int, strands: bool) -> dict[str, torch.Tensor]:
        """One state of shard k: occupancy, orientation (float32, renormalised), and strands if asked."""
        shard = self.shard(k)
        occ = shard.read("states/occupancy", row)
        if not occ.any():
            raise DatasetError(shard.path, f"state {row} has no occupied voxel (missing or zeroed chunk)")
        ori = shard.read("states/orientation", row).astype(np.float32)
        norm = np.linalg.norm(ori, axis=-1, keepdims=True)
        ori = canonical_sign(np.where(norm > 0, ori / np.maximum(norm, 1e-12), 0.0)).astype(np.float32)
        out = {"occupancy": torch.from_numpy(occ), "orientation": torch.from_numpy(ori)}
        if strands:
            rest = shard.read("hair/rest")
            out["strands"] = torch.from_numpy(rest + shard.read("states/displacement", row).astype(np.float32))
        return out


class TransitionDataset(Dataset):
    """Kept transitions of a dataset folder (see the module docstring for the items).

    split: "train" (training styles), "unseen", or "all"; styles: a subset of the dataset's styles;
    motion: how key poses and motion maps are made; motion_map: include the dense map; motion_dtype: its dtype;
    strands: include the raw strands of both states.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        split: Split = "train",
        styles: Sequence[str] | None = None,
        motion: MotionConfig = MotionConfig(),
        motion_map: bool = True,
        motion_dtype: torch.dtype = torch.float32,
        strands: bool = False,
    ):
        self.shards = _ShardSet(root, split, styles)
        self.motion, self.motion_map, self.motion_dtype, self.strands = motion, motion_map, motion_dtype, strands
        columns = ("before", "after", "world", "step_start", "active_stop", "duration_s")
        index, data = [], {c: [] for c in columns}
        for k in range(len(self.shards)):
            shard = self.shards.shard(k)
            keep = np.flatnonzero(shard.read("transitions/reason") == 0)
            index.append(np.stack([np.full(len(keep), k), keep], axis=1))
            for c in columns:
                data[c].append(shard.read(f"transitions/{c}")[keep])
        self._index = np.concatenate(index) if index else np.zeros((0, 2), np.int64)  # [T, 2] shard, row
        self._columns = {c: np.concatenate(v) if v else np.zeros(0) for c, v in data.items()}

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, i: int) -> dict:
        if not 0 <= i < len(self):
            raise IndexError(f"transition {i} out of range [0, {len(self)})")
        k = int(self._index[i, 0])
        col = {c: v[i] for c, v in self._columns.items()}
        shard = self.shards.shard(k)
        before = self.shards.state(k, int(col["before"]), self.strands)
        after = self.shards.state(k, int(col["after"]), self.strands)
        world = int(col["world"])
        track = ToolTrack.per_step(shard.read("tool/tip", world), shard.read("tool/axis", world))
        tips, axes = track.window(int(col["step_start"]), int(col["active_stop"])).key_poses(self.motion.num_poses)
        item = {
            **before,
            **{f"next_{key}": value for key, value in after.items()},
            "key_tips": torch.from_numpy(tips.astype(np.float32)),
            "key_axes": torch.from_numpy(axes.astype(np.float32)),
            "duration_s": torch.tensor(float(col["duration_s"]), dtype=torch.float32),
            "index": i,
            "style": self.shards.styles[k],
        }
        if self.motion_map:
            item["motion"] = motion_map_from_poses(
                item["key_tips"][None], item["key_axes"][None], self.shards.grid, self.motion, dtype=self.motion_dtype
            )[0]
        return item

    def locate(self, i: int) -> tuple[Path, int]:
        """(shard path, transition row) of item i."""
        return self.shards.paths[int(self._index[i, 0])], int(self._index[i, 1])


class StateDataset(Dataset):
    """Valid recorded states of a dataset folder, for the state-space pre-training (module docstring)."""

    def __init__(
        self, root: str | Path, *, split: Split = "train", styles: Sequence[str] | None = None, strands: bool = False
    ):
        self.shards = _ShardSet(root, split, styles)
        self.strands = strands
        index, seen = [], set()
        for k in range(len(self.shards)):
            valid = self.shards.shard(k).read("states/valid")
            rows = np.flatnonzero(valid)
            if self.shards.styles[k] in seen:
                rows = rows[rows != 0]  # the style's rest state, already taken from its first shard
            seen.add(self.shards.styles[k])
            index.append(np.stack([np.full(len(rows), k), rows], axis=1))
        self._index = np.concatenate(index) if index else np.zeros((0, 2), np.int64)

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, i: int) -> dict:
        if not 0 <= i < len(self):
            raise IndexError(f"state {i} out of range [0, {len(self)})")
        k, row = (int(v) for v in self._index[i])
        return {**self.shards.state(k, row, self.strands), "index": i, "style": self.shards.styles[k]}


def make_loader(
    dataset: Dataset,
    batch_size: int,
    *,
    seed: int = 0,
    epoch: int = 0,
    shuffle: bool = True,
    rank: int | None = None,
    world_size: int | None = None,
    num_workers: int = 0,
    drop_last: bool = False,
) -> DataLoader:
    """A DataLoader whose order depends only on (seed, epoch): a `DistributedSampler` over `world_size`
    ranks (default: torch.distributed's when initialised, else $WORLD_SIZE / $RANK, else one process).
    Call `loader.sampler.set_epoch(e)` before each later epoch."""
    if world_size is None or rank is None:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            world_size, rank = torch.distributed.get_world_size(), torch.distributed.get_rank()
        else:
            world_size, rank = int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("RANK", 0))
    sampler = DistributedSampler(
        dataset, num_replicas=world_size, rank=rank, shuffle=shuffle, seed=seed, drop_last=drop_last
    )
    sampler.set_epoch(epoch)
    return DataLoader(dataset, batch_size=batch_size, sampler=sampler, num_workers=num_workers, drop_last=drop_last)
