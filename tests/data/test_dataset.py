"""Loaders: the right tensors, deterministic shuffling, DistributedSampler, clear errors on broken shards."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from hairbot.data import (
    DatasetError,
    Shard,
    StateDataset,
    TransitionDataset,
    make_loader,
    preset_config,
)
from hairbot.data.generate import generate_dataset
from hairbot.data.store import complete_shards
from hairbot.state.motion import MotionConfig
from tests.data.helpers import STYLES, TINY


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "ds"
    generate_dataset(preset_config("cpu-small", styles=STYLES, motions=4, seed=3, **TINY), out, progress=False)
    return out


def kept(root: Path, style: str) -> int:
    return sum(Shard(p).attrs["stats"]["transitions"] for n, p in complete_shards(root).items() if n.startswith(style))


def test_splits_select_styles_and_count_the_kept_transitions(root):
    train, unseen = TransitionDataset(root), TransitionDataset(root, split="unseen")
    assert len(train) == kept(root, "long_straight_middle") > 0
    assert len(unseen) == kept(root, "pixie") > 0
    assert {train[i]["style"] for i in (0, len(train) - 1)} == {"long_straight_middle"}
    assert len(TransitionDataset(root, split="all", motion_map=False)) == len(train) + len(unseen)
    assert len(TransitionDataset(root, split="all", styles=["pixie"], motion_map=False)) == len(unseen)


def test_transition_items_hold_state_motion_and_next_state(root):
    data = TransitionDataset(root, split="all", strands=True)
    item = data[1]
    assert item["occupancy"].shape == item["next_occupancy"].shape == (64, 64, 128)
    assert item["occupancy"].dtype == torch.bool
    assert item["orientation"].shape == (64, 64, 128, 3) and item["orientation"].dtype == torch.float32
    norms = item["orientation"][item["occupancy"]].norm(dim=-1)
    assert torch.allclose(norms, torch.ones_like(norms), atol=1e-6)
    assert (item["orientation"][~item["occupancy"]] == 0).all()
    assert (item["orientation"][item["occupancy"]][:, 2] >= 0).all()  # canonical sign
    assert item["motion"].shape == (64, 64, 128, 16, 2)
    assert item["key_tips"].shape == item["key_axes"].shape == (16, 3)
    assert item["strands"].shape == (60, 16, 3)
    # The same numbers as the shard: key poses as stored, states of the recorded rows.
    path, row = data.locate(1)
    shard = Shard(path)
    np.testing.assert_allclose(item["key_tips"].numpy(), shard.read("transitions/key_tips", row), atol=1e-6)
    after = int(shard.read("transitions/after", row))
    np.testing.assert_array_equal(item["next_occupancy"].numpy(), shard.read("states/occupancy", after))
    np.testing.assert_allclose(
        item["next_strands"].numpy(),
        shard.read("hair/rest") + shard.read("states/displacement", after).astype(np.float32),
    )
    np.testing.assert_array_equal(item["strands"][:, :2], item["next_strands"][:, :2])  # roots are pinned
    # The motion map's valid voxels surround the key poses' centre lines (distance in [0, 1]).
    valid = item["motion"][..., 1] > 0
    assert valid.any() and (item["motion"][..., 0][valid] <= 1.0).all()
    # Another K recomputes the key poses from the stored tool track.
    eight = TransitionDataset(root, split="all", motion=MotionConfig(num_poses=8), motion_map=False)[1]
    np.testing.assert_allclose(eight["key_tips"][[0, -1]], item["key_tips"][[0, -1]], atol=1e-6)


def test_state_dataset_serves_every_valid_state_once(root):
    states = StateDataset(root, split="all")
    shards = [Shard(p) for p in complete_shards(root).values()]
    assert len(states) == sum(int(s.read("states/valid").sum()) for s in shards)  # one shard per style here
    item = states[0]
    assert item["occupancy"].shape == (64, 64, 128) and item["occupancy"].any()


def test_shuffling_is_deterministic_by_seed_and_splits_across_ranks(root):
    data = TransitionDataset(root, split="all", motion_map=False)

    def order(seed: int, **kw) -> list[int]:
        return list(iter(make_loader(data, 4, seed=seed, **kw).sampler))

    first = order(0, world_size=1, rank=0)
    assert sorted(first) == list(range(len(data)))
    assert order(0, world_size=1, rank=0) == first
    assert order(1, world_size=1, rank=0) != first
    assert order(0, world_size=1, rank=0, epoch=1) != first
    ranks = [order(0, world_size=2, rank=r) for r in (0, 1)]
    assert not set(ranks[0]) & set(ranks[1]) or len(data) % 2  # padded by one when odd
    assert set(ranks[0]) | set(ranks[1]) == set(range(len(data)))
    workers = [int(i) for b in make_loader(data, 4, seed=0, world_size=1, rank=0, num_workers=2) for i in b["index"]]
    assert workers == first
    batch = next(iter(make_loader(data, 2, world_size=1, rank=0)))
    assert batch["occupancy"].shape == (2, 64, 64, 128) and len(batch["style"]) == 2


def test_missing_and_corrupt_shards_raise_errors_naming_them(root, tmp_path):
    broken = tmp_path / "ds"
    shutil.copytree(root, broken)
    shards = complete_shards(broken)
    pixie = shards["pixie-0000"]
    chunk = next(p for p in (pixie / "states" / "occupancy" / "c").rglob("*") if p.is_file())
    chunk.write_bytes(chunk.read_bytes()[:20] + b"garbage" * 10)
    states = StateDataset(broken, split="unseen")  # opening reads only the index columns
    with pytest.raises(DatasetError, match=r"pixie-0000\.zarr: cannot read states/occupancy\[\d+\]"):
        for i in range(len(states)):
            states[i]
    (shards["long_straight_middle-0000"] / "zarr.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"long_straight_middle-0000\.zarr: corrupt shard metadata"):
        TransitionDataset(broken)
    shutil.rmtree(shards["long_straight_middle-0000"])
    with pytest.raises(DatasetError, match=r"long_straight_middle-0000\.zarr: shard missing"):
        StateDataset(broken)
    assert len(StateDataset(broken, split="unseen")) > 0  # the other split does not need it


def test_every_public_name_exists():
    import hairbot.data

    assert not [name for name in hairbot.data.__all__ if not hasattr(hairbot.data, name)]
