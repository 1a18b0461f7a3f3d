"""A combing dataset folder (`hairbot data generate`) as frames, two per kept transition (the `hairbot data
show` index): the state before the stroke, then the state after it (coloured by displacement from before,
which is drawn beside it). Each frame carries the recorded voxel state and the transition's key tool poses as
its stroke. Items are read from the zarr shards when their frame is shown (the last few are kept)."""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np

from hairbot.errors import HairbotError
from hairbot.viewer.errors import ViewerError
from hairbot.viewer.source import Frame, Source

CACHED_ITEMS = 4
"""Transitions kept in memory."""


class DatasetSource(Source):
    """Frames 2i and 2i + 1 are transition i before and after. `dataset`: a TransitionDataset with
    strands=True (or anything with its `__len__`, `__getitem__` items and `shards.grid`)."""

    kind = "dataset"

    def __init__(self, dataset, path: Path, title: str = ""):
        self.dataset = dataset
        self.path = Path(path)
        self.title = title or f"dataset {self.path.name}: {len(dataset)} transitions"
        self._items: OrderedDict[int, dict] = OrderedDict()

    @classmethod
    def open(cls, root: Path) -> "DatasetSource":
        """Every kept transition of the dataset at `root` (all splits); while it is still being generated, of
        the styles whose shards are all written."""
        from hairbot.data.dataset import TransitionDataset
        from hairbot.data.store import complete_shards, read_manifest

        try:
            manifest = read_manifest(root)
            present = complete_shards(root)
            styles = [
                s
                for s in manifest["config"]["styles"]
                if all(u in present for u in manifest["units"] if u.rsplit("-", 1)[0] == s)
            ]
            if not styles:
                raise ViewerError(f"{root}: no style of the dataset is complete yet ({len(present)} shards written)")
            dataset = TransitionDataset(root, split="all", styles=styles, motion_map=False, strands=True)
        except HairbotError as exc:
            raise ViewerError(str(exc) if str(root) in str(exc) else f"{root}: {exc}") from None
        except (KeyError, TypeError) as exc:
            raise ViewerError(f"{root}: dataset.json lacks {exc} (not a `hairbot data generate` manifest)") from None
        if len(dataset) == 0:
            raise ViewerError(f"{root}: the dataset holds no kept transition")
        total = len(manifest["config"]["styles"])
        partial = f" ({len(styles)} of {total} styles complete)" if len(styles) < total else ""
        return cls(dataset, root, f"dataset {Path(root).name}: {len(dataset)} transitions{partial}")

    def __len__(self) -> int:
        return 2 * len(self.dataset)

    def _item(self, i: int) -> dict:
        if i not in self._items:
            try:
                self._items[i] = self.dataset[i]
            except HairbotError as exc:
                raise ViewerError(f"{self.path}: transition {i}: {exc}") from None
            while len(self._items) > CACHED_ITEMS:
                self._items.popitem(last=False)
        return self._items[i]

    def frame(self, index: int) -> Frame:
        from hairbot.state.grid import HairState
        from hairbot.stroke import Stroke

        index = self.check_index(index)
        i, after = divmod(index, 2)
        item = self._item(i)
        prefix = "next_" if after else ""
        before = _array(item["strands"])
        strands = _array(item[f"{prefix}strands"])
        state = HairState(
            occupancy=_array(item[f"{prefix}occupancy"]).astype(bool),
            orientation=_array(item[f"{prefix}orientation"]),
            grid=self.dataset.shards.grid,
        )
        duration = max(float(_array(item["duration_s"])), 1e-3)
        stroke = Stroke(tips=_array(item["key_tips"]), axes=_array(item["key_axes"]), duration_s=duration)
        style = item.get("style", "?")
        return Frame(
            label=f"transition {i} {'after' if after else 'before'} ({style}, {duration:.2f} s of combing)",
            strands=strands,
            reference=before,
            beside=before if after else None,
            beside_label="before" if after else "",
            state=state,
            stroke=stroke,
            tool_t_s=duration if after else 0.0,
            text=f"- transition {i} of {len(self.dataset)}\n- style: {style}\n- stroke: {duration:.2f} s",
        )


def _array(value) -> np.ndarray:
    """A tensor or array as numpy."""
    return value.numpy() if hasattr(value, "numpy") else np.asarray(value)
