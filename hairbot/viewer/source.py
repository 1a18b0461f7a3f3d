"""What the viewer plays back: a `Source` (a run folder, a dataset, an episode, an arm track, a bare scene) is a
sequence of `Frame`s, and `open_source` picks the kind from the path.

Kinds, by what the path holds:
    sim run        a folder with initial.npz and final.npz (`hairbot sim --out`), or hair_before.npz and
                   hair_after.npz (`hairbot execute --sim --out`)
    dataset        a folder with dataset.json (`hairbot data generate`)
    episode        a folder with episode.json (`hairbot demo --out`)
    execution log  a .jsonl file (a run log: one JSON object per line, `hairbot.viewer.arm_track`), or a folder
                   of them (the newest by name: `hairbot execute`'s hairbot-runs/run-<UTC time>.jsonl)
    arm plan       a .json with "t" and "q" (`hairbot execute --json`)
    scene          a MuJoCo .xml (the scene alone)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hairbot.stroke import Stroke
from hairbot.viewer.errors import ViewerError

if TYPE_CHECKING:
    from hairbot.state.grid import HairState

KINDS = ("sim run", "dataset", "episode", "execution log", "arm plan", "scene")
"""Kinds of path the viewer reads (module docstring)."""
EXECUTION_LOG = "execution.jsonl"
"""File name of an execution log inside a run folder (a folder with another single .jsonl file works too)."""


@dataclass(frozen=True, kw_only=True)
class Frame:
    """One instant to show. Hair arrays are [S, N, 3] m in the head frame; None leaves a layer empty."""

    label: str
    """One line naming the instant (shown under the timeline)."""
    strands: np.ndarray | None = None
    """The hair."""
    reference: np.ndarray | None = None
    """Where the hair's vertices were (initial, goal, before the stroke): the displacement colouring's zero."""
    beside: np.ndarray | None = None
    """A second hair drawn beside the first (the predicted next state, the state before)."""
    beside_label: str = ""
    """What `beside` is."""
    state: "HairState | None" = None
    """The voxel state; None: the viewer voxelizes `strands` when the layer is on."""
    stroke: Stroke | None = None
    """The stroke of this instant: its tip path, motion map and (at `tool_t_s`) the comb."""
    tool_t_s: float | None = None
    """Time along `stroke` where the comb is drawn, s; None: no comb."""
    other_strokes: tuple[Stroke, ...] = ()
    """Further tip paths drawn in the messing colour (an episode's messing strokes)."""
    arm_q: np.ndarray | None = None
    """Arm joint angles [6] rad; None: the scene's home."""
    text: str = ""
    """Markdown with the instant's numbers."""


class Source:
    """A sequence of frames of one kind. Subclasses set `kind`, `path`, `title` and implement `__len__` and
    `frame`; the attributes below them are optional (None: nothing to draw)."""

    kind: str = "?"
    path: Path
    title: str = ""
    curve: tuple[str, np.ndarray] | None = None
    """(what the values are, values [F]) plotted against the frame index, or None."""
    arm_track: np.ndarray | None = None
    """[T, 6] rad, every arm configuration of the track (planned or executed), or None."""
    scene_path: Path | None = None
    """The MuJoCo scene to draw; None: the combing scene."""
    camera_poses: np.ndarray | None = None
    """[V, 4, 4] T_head_cam (OpenCV axes) of the source's perception views, or None (the viewer then offers
    the default capture's viewpoints)."""
    camera_intrinsics: object | None = None
    """`hairbot.perception.cameras.Intrinsics` of those views; None: the D405's."""

    def __len__(self) -> int:
        """Number of frames (at least 1)."""
        raise NotImplementedError

    def frame(self, index: int) -> Frame:
        """Frame `index`, 0 <= index < len(self)."""
        raise NotImplementedError

    def check_index(self, index: int) -> int:
        """`index` if 0 <= index < len(self), else ViewerError."""
        if not 0 <= int(index) < len(self):
            raise ViewerError(f"{self.path}: frame {index} out of range [0, {len(self)})")
        return int(index)


@dataclass(kw_only=True)
class FrameList(Source):
    """A source whose frames are all in memory."""

    kind: str
    path: Path
    title: str
    frames: list[Frame] = field(default_factory=list)
    curve: tuple[str, np.ndarray] | None = None
    arm_track: np.ndarray | None = None
    scene_path: Path | None = None
    camera_poses: np.ndarray | None = None
    camera_intrinsics: object | None = None

    def __len__(self) -> int:
        return len(self.frames)

    def frame(self, index: int) -> Frame:
        return self.frames[self.check_index(index)]


def read_json(path: Path) -> object:
    """A JSON file's value; ViewerError naming the file if it is unreadable or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except OSError as exc:
        raise ViewerError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ViewerError(f"{path}: not valid JSON ({exc})") from None


def _folder_log(folder: Path) -> Path | None:
    """The execution log in `folder`: EXECUTION_LOG, else its last .jsonl file by name (the newest of
    `hairbot execute`'s run-<UTC time>.jsonl logs), else None."""
    if (folder / EXECUTION_LOG).is_file():
        return folder / EXECUTION_LOG
    logs = sorted(p for p in folder.glob("*.jsonl") if p.is_file())
    return logs[-1] if logs else None


def source_kind(path: Path) -> str:
    """Which of `KINDS` the path is; ViewerError saying what was expected otherwise."""
    path = Path(path)
    if not path.exists():
        raise ViewerError(f"{path}: no such file or folder")
    if path.is_dir():
        from hairbot.viewer.sim_run import sim_files

        if sim_files(path) is not None:
            return "sim run"
        if (path / "dataset.json").is_file():
            return "dataset"
        if (path / "episode.json").is_file():
            return "episode"
        if _folder_log(path) is not None:
            return "execution log"
    else:
        suffix = path.suffix.lower()
        if suffix == ".xml":
            return "scene"
        if suffix == ".jsonl":
            return "execution log"
        if suffix == ".json":
            value = read_json(path)
            if isinstance(value, dict) and "t" in value and "q" in value:
                return "arm plan"
    raise ViewerError(
        f"{path}: not a path the viewer reads; expected a `hairbot sim` folder (initial.npz, final.npz), a "
        f"dataset folder (dataset.json), an episode folder (episode.json), an execution log (.jsonl), a "
        f"`hairbot execute --json` plan or a MuJoCo scene (.xml)"
    )


def open_source(path: str | Path) -> Source:
    """The `Source` for `path` (module docstring: the kinds); ViewerError for anything else."""
    path = Path(path)
    kind = source_kind(path)
    if kind == "sim run":
        from hairbot.viewer.sim_run import open_sim_run

        return open_sim_run(path)
    if kind == "dataset":
        from hairbot.viewer.dataset_source import DatasetSource

        return DatasetSource.open(path)
    if kind == "episode":
        from hairbot.viewer.episode_source import open_episode

        return open_episode(path)
    if kind in ("execution log", "arm plan"):
        from hairbot.viewer.arm_track import open_arm_plan, open_execution_log

        if kind == "arm plan":
            return open_arm_plan(path)
        return open_execution_log(_folder_log(path) if path.is_dir() else path)
    return FrameList(
        kind="scene", path=path, title=f"scene {path.name}", frames=[Frame(label=path.name)], scene_path=path
    )
