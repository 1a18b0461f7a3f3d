"""The layers of one frame as payloads (`hairbot.viewer.payloads`), for the toggles that are on: the hair, the
hair beside it, the voxel state, the motion map, the stroke's tip path and the comb, the messing strokes. All
in the head frame. Voxelizing strands and motion maps are the slow parts; `LayerBuilder` keeps the last few."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from hairbot.viewer.hair import strand_segments
from hairbot.viewer.payloads import Points, Segments
from hairbot.viewer.source import Frame
from hairbot.viewer.tool import MESS_COLOR, stroke_path, tool_at

CACHED = 8
"""Voxel states and motion maps kept (each, by frame)."""
MAX_HAIR_SEGMENTS = 120_000
"""Most line segments sent per hair (every k-th strand beyond it): the paper's 2,000 x 100 strands would be
198,000 segments, about 6 MB a frame, slow through an SSH forward."""


@dataclass(kw_only=True)
class LayerToggles:
    """Which layers are on, and how the hair is coloured."""

    hair: bool = True
    """The frame's hair (line segments)."""
    beside: bool = True
    """The second hair (predicted, before, initial) beside the first."""
    voxels: bool = False
    """Occupied voxels coloured by orientation."""
    motion: bool = False
    """The stroke's motion map."""
    tool_path: bool = True
    """The stroke's tip path, the comb and any messing strokes' paths."""
    color_by: str = "depth"
    """depth | displacement."""


class LayerBuilder:
    """Builds `layers(frame_index, frame, toggles)`, caching the slow layers by frame index; each hair is
    thinned to `max_hair_segments`."""

    def __init__(self, cached: int = CACHED, max_hair_segments: int = MAX_HAIR_SEGMENTS):
        self.cached = cached
        self.max_hair_segments = max_hair_segments
        self._voxels: OrderedDict[int, Points] = OrderedDict()
        self._motion: OrderedDict[int, Points | None] = OrderedDict()

    def _remember(self, cache: OrderedDict, key: int, make):
        if key not in cache:
            cache[key] = make()
            while len(cache) > self.cached:
                cache.popitem(last=False)
        return cache[key]

    def layers(self, index: int, frame: Frame, toggles: LayerToggles) -> dict[str, Segments | Points | None]:
        """Payloads by layer name (hair, beside, voxels, motion, tool_path, tool, other_paths): None where the
        layer is off or the frame has nothing for it."""
        out: dict[str, Segments | Points | None] = dict.fromkeys(
            ("hair", "beside", "voxels", "motion", "tool_path", "tool", "other_paths")
        )
        if toggles.hair and frame.strands is not None:
            out["hair"] = strand_segments(
                frame.strands, toggles.color_by, frame.reference, max_segments=self.max_hair_segments
            )
        if toggles.beside and frame.beside is not None:
            out["beside"] = strand_segments(frame.beside, "depth", max_segments=self.max_hair_segments)
        if toggles.voxels and (frame.state is not None or frame.strands is not None):
            out["voxels"] = self._remember(self._voxels, index, lambda: frame_voxels(frame))
        if toggles.motion and frame.stroke is not None:
            out["motion"] = self._remember(self._motion, index, lambda: frame_motion(frame))
        if toggles.tool_path:
            if frame.stroke is not None:
                out["tool_path"] = stroke_path(frame.stroke)
                if frame.tool_t_s is not None:
                    out["tool"] = tool_at(frame.stroke, frame.tool_t_s)
            if frame.other_strokes:
                out["other_paths"] = Segments.join([stroke_path(s, MESS_COLOR) for s in frame.other_strokes])
        return out


def frame_voxels(frame: Frame) -> Points:
    """The frame's voxel state as points (its recorded state, or its strands voxelized)."""
    from hairbot.viewer.voxels import strands_state, voxel_points

    state = frame.state if frame.state is not None else strands_state(np.asarray(frame.strands))
    return voxel_points(state)


def frame_motion(frame: Frame) -> Points:
    """The motion map of the frame's stroke on the state's grid (the default grid without a state)."""
    from hairbot.state.grid import GridConfig
    from hairbot.viewer.motion import motion_points

    grid = frame.state.grid if frame.state is not None else GridConfig()
    return motion_points(frame.stroke, grid)
