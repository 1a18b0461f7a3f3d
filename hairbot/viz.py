"""Pictures of hair states: orthographic views of the voxel grid, motion maps over it, and state differences.

Every view projects the grid along one head-frame axis: each pixel column shows the occupied voxel nearest the
viewer (hair in front of the mannequin, which is drawn grey from `hairbot.head.mannequin_implicit`), shaded
darker with depth. Hair colour is the orientation as RGB = |direction| (x red: across, y green: front-back,
z blue: up-down). Views, named from where the viewer stands (image right, image up):

    front (at +y): -x, +z    right (at +x, the subject's right; head.py): +y, +z
    back  (at -y): +x, +z    left (at -x): -y, +z
(right-handed cameras, as MuJoCo's and hairbot.hair.render's: the front view shows the subject's right on
the image's left, as a person facing them sees it).

Images are uint8 RGB [H, W, 3]; `save_png` writes them. One voxel is `scale` x `scale` pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from hairbot.errors import ConfigError
from hairbot.files import save_png  # noqa: F401  (re-exported)
from hairbot.head import mannequin_implicit
from hairbot.state.grid import GridConfig, HairState
from hairbot.state.motion import MotionConfig, key_poses, motion_map
from hairbot.stroke import Stroke

BACKGROUND = (24, 24, 24)
HEAD_GREY = 150
ONLY_A = (230, 70, 60)
ONLY_B = (60, 150, 255)
SAME_GREY = (90, 90, 90)
TURNED = (255, 225, 40)
DEFAULT_VIEWS = ("front", "right", "back")


@dataclass(frozen=True)
class _View:
    depth_axis: int  # head-frame axis the view looks along
    toward_viewer: int  # +1: the viewer is on the + side of depth_axis
    right_axis: int  # head-frame axis along image right
    right_sign: int


VIEWS = {
    "front": _View(depth_axis=1, toward_viewer=1, right_axis=0, right_sign=-1),
    "back": _View(depth_axis=1, toward_viewer=-1, right_axis=0, right_sign=1),
    "right": _View(depth_axis=0, toward_viewer=1, right_axis=1, right_sign=1),
    "left": _View(depth_axis=0, toward_viewer=-1, right_axis=1, right_sign=-1),
}
"""The named views (see the module docstring)."""


def _view(name: str) -> _View:
    if name not in VIEWS:
        raise ConfigError(f"unknown view {name!r}; expected one of {sorted(VIEWS)}")
    return VIEWS[name]


def _to_view(volume: np.ndarray, view: _View) -> np.ndarray:
    """[X, Y, Z, ...] -> [rows (z, top first), cols (image right), depth (nearest first), ...]."""
    order = [2, view.right_axis, view.depth_axis]
    v = np.moveaxis(volume, order, [0, 1, 2])
    v = v[::-1]  # top row is the highest z
    if view.right_sign < 0:
        v = v[:, ::-1]
    if view.toward_viewer > 0:
        v = v[:, :, ::-1]
    return v


def _first_hit(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mask [R, C, D] -> (depth index of the first true voxel [R, C], any [R, C])."""
    return mask.argmax(axis=-1), mask.any(axis=-1)


@lru_cache(maxsize=4)
def _head_volume(grid: GridConfig) -> np.ndarray:
    """[X, Y, Z] bool, voxel centres inside the mannequin."""
    return mannequin_implicit(grid.centers()) < 0.0


def _shade(depth: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """Brightness from 1 (the nearest hit) to 0.4 (the farthest hit). depth, hit [R, C] -> [R, C, 1]."""
    if not hit.any():
        return np.ones(depth.shape + (1,))
    near, far = depth[hit].min(), depth[hit].max()
    return (1.0 - 0.6 * (depth - near) / max(far - near, 1))[..., None]


def _unbatched(state: HairState) -> HairState:
    state = state.to_numpy()
    if state.batch_shape:
        raise ConfigError(f"viz: expected an unbatched state, received batch shape {state.batch_shape}")
    return state


def _panel(
    colour: np.ndarray, hit: np.ndarray, depth: np.ndarray, head: bool, grid: GridConfig, view: _View
) -> np.ndarray:
    """Compose one view: hair colour [R, C, 3] where hit, the head behind it, background elsewhere -> uint8."""
    image = np.empty(colour.shape, dtype=np.float64)
    image[:] = BACKGROUND
    if head:
        head_depth, head_hit = _first_hit(_to_view(_head_volume(grid), view))
        grey = HEAD_GREY * _shade(head_depth, head_hit)
        image = np.where(head_hit[..., None], grey, image)
        hit = hit & (~head_hit | (depth <= head_depth))
    image = np.where(hit[..., None], colour * _shade(depth, hit), image)
    return np.clip(image, 0, 255).astype(np.uint8)


def _upscale(image: np.ndarray, scale: int) -> np.ndarray:
    return np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)


@dataclass(frozen=True)
class _Line:
    """A line drawn over a panel, in voxel units of the view (x right, y down), with a dot at its start."""

    start: tuple[float, float]
    end: tuple[float, float]
    colour: tuple[int, int, int]


_Panel = tuple[np.ndarray, str, Sequence[_Line]]


def _figure(panels: Sequence[Sequence[_Panel]], scale: int, gap: int = 4) -> np.ndarray:
    """Rows of (voxel-resolution panel, label, lines) -> one image. Rows of voxels empty (background) in every
    panel are cropped (keeping a 2-voxel margin); panels are upscaled, drawn on, labelled and padded."""
    if scale < 1:
        raise ConfigError(f"viz: expected scale >= 1 pixel per voxel, received {scale}")
    images = [p for row in panels for p, _, _ in row]
    content = np.zeros(max(p.shape[0] for p in images), dtype=bool)
    for p in images:
        content[: p.shape[0]] |= (p != BACKGROUND).any(axis=(1, 2))
    rows = np.flatnonzero(content)
    top, bottom = (max(rows[0] - 2, 0), rows[-1] + 3) if len(rows) else (0, len(content))
    h = (bottom - top) * scale
    w = max(p.shape[1] for p in images) * scale
    cols = max(len(row) for row in panels)
    out = np.empty((len(panels) * (h + gap) + gap, cols * (w + gap) + gap, 3), dtype=np.uint8)
    out[:] = (12, 12, 12)
    for r, row in enumerate(panels):
        for c, (p, text, lines) in enumerate(row):
            tile = np.empty((h, w, 3), dtype=np.uint8)
            tile[:] = BACKGROUND
            up = _upscale(p[top:bottom], scale)
            tile[: up.shape[0], : up.shape[1]] = up
            for line in lines:
                a = (int(round(line.start[0] * scale)), int(round((line.start[1] - top) * scale)))
                b = (int(round(line.end[0] * scale)), int(round((line.end[1] - top) * scale)))
                cv2.line(tile, a, b, line.colour, 1, cv2.LINE_AA)
                cv2.circle(tile, a, 2, (80, 255, 120), -1, cv2.LINE_AA)
            cv2.putText(tile, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (235, 235, 235), 1, cv2.LINE_AA)
            y, x = gap + r * (h + gap), gap + c * (w + gap)
            out[y : y + h, x : x + w] = tile
    return out


def _state_view(state: HairState, view: _View, head: bool) -> np.ndarray:
    occ = _to_view(state.occupancy, view)
    ori = _to_view(state.orientation, view)
    depth, hit = _first_hit(occ)
    rows, cols = np.indices(depth.shape)
    colour = np.abs(ori[rows, cols, depth]) * 255.0
    return _panel(colour, hit, depth, head, state.grid, view)


def render_state(
    state: HairState, views: Sequence[str] = DEFAULT_VIEWS, scale: int = 4, head: bool = True, title: str = ""
) -> np.ndarray:
    """The state from each view, side by side; RGB = |orientation|. -> uint8 [H, W, 3] RGB."""
    state = _unbatched(state)
    return _figure([[(_state_view(state, _view(v), head), f"{title} {v}".strip(), ()) for v in views]], scale)


def _project(points: np.ndarray, grid: GridConfig, view: _View) -> np.ndarray:
    """Head-frame points [P, 3] m -> view coordinates (x right, y down) [P, 2] in voxel units."""
    g = grid.world_to_grid(points)  # voxel units, centre of voxel i at i + 0.5
    size = np.asarray(grid.shape)
    right = g[:, view.right_axis] if view.right_sign > 0 else size[view.right_axis] - g[:, view.right_axis]
    down = size[2] - g[:, 2]
    return np.stack([right, down], axis=-1)


def render_motion(
    state: HairState,
    stroke: Stroke,
    config: MotionConfig = MotionConfig(),
    views: Sequence[str] = DEFAULT_VIEWS,
    scale: int = 4,
    head: bool = True,
) -> np.ndarray:
    """The state with the stroke's motion map over it: the contact cylinders of all K key poses as a heat map
    (bright = close to the centre line, the column's nearest valid distance), and each key pose's centre line
    drawn from dark (first pose) to white (last). -> uint8 [H, W, 3] RGB."""
    state = _unbatched(state)
    field = motion_map(stroke, state.grid, config).numpy()  # [X, Y, Z, K, 2]
    valid = field[..., 1] > 0
    distance = np.where(valid, field[..., 0], np.inf).min(axis=-1)  # [X, Y, Z], inf outside every cylinder
    tips, axes = key_poses(stroke, config.num_poses)
    panels = []
    for name in views:
        view = _view(name)
        base = _state_view(state, view, head).astype(np.float64)
        base = np.where((base != BACKGROUND).any(-1, keepdims=True), 0.6 * base, base)
        near = _to_view(distance, view).min(axis=-1)  # [R, C]
        covered = np.isfinite(near)
        heat = cv2.applyColorMap(
            np.clip(255.0 * (1.0 - np.where(covered, near, 1.0)), 0, 255).astype(np.uint8), cv2.COLORMAP_INFERNO
        )[..., ::-1].astype(np.float64)
        base = np.where(covered[..., None], 0.35 * base + 0.65 * heat, base)
        start = _project(tips, state.grid, view)
        end = _project(tips + axes * config.tool_length_m, state.grid, view)
        lines = [
            _Line(start=tuple(p), end=tuple(q), colour=(level, level, level))
            for p, q, level in zip(start, end, np.linspace(80, 255, len(start)).astype(int).tolist())
        ]
        panels.append((base.astype(np.uint8), f"motion {name}", lines))
    return _figure([panels], scale)


def _angle_colour(angle_deg: np.ndarray) -> np.ndarray:
    """Orientation difference 0..90 degrees -> RGB [..., 3] float, grey at 0 to yellow at 90."""
    f = np.clip(np.asarray(angle_deg) / 90.0, 0.0, 1.0)[..., None]
    return (1.0 - f) * np.array(SAME_GREY, dtype=np.float64) + f * np.array(TURNED, dtype=np.float64)


def render_comparison(
    a: HairState,
    b: HairState,
    views: Sequence[str] = DEFAULT_VIEWS,
    scale: int = 4,
    head: bool = True,
    titles: tuple[str, str] = ("A", "B"),
    legend: bool = True,
) -> np.ndarray:
    """Two states side by side and their difference, one row per view: voxels only in A red, only in B blue,
    in both coloured by the angle between their orientations (grey at 0 deg -> yellow at 90); with `legend`, a
    key to those colours under the rows. -> uint8 RGB."""
    a, b = _unbatched(a), _unbatched(b)
    if a.grid != b.grid:
        raise ConfigError(f"render_comparison: states on different grids: {a.grid} and {b.grid}")
    both = a.occupancy & b.occupancy
    cos = np.abs((a.orientation * b.orientation).sum(-1)).clip(0.0, 1.0)
    angle = np.degrees(np.arccos(cos))
    colour = np.zeros(a.occupancy.shape + (3,))
    colour[a.occupancy & ~both] = ONLY_A
    colour[b.occupancy & ~both] = ONLY_B
    colour[both] = _angle_colour(angle[both])
    union = a.occupancy | b.occupancy
    rows = []
    for name in views:
        view = _view(name)
        depth, hit = _first_hit(_to_view(union, view))
        r, c = np.indices(depth.shape)
        diff = _panel(_to_view(colour, view)[r, c, depth], hit, depth, head, a.grid, view)
        rows.append(
            [
                (_state_view(a, view, head), f"{titles[0]} {name}", ()),
                (_state_view(b, view, head), f"{titles[1]} {name}", ()),
                (diff, f"diff {name}", ()),
            ]
        )
    figure = _figure(rows, scale)
    if not legend:
        return figure
    return np.concatenate([figure, difference_legend(figure.shape[1], titles)], axis=0)


LEGEND_BACKGROUND = (12, 12, 12)
_LEGEND_TEXT = (235, 235, 235)


def difference_legend(width: int, titles: tuple[str, str] = ("A", "B"), height: int = 26) -> np.ndarray:
    """The key to `render_comparison`'s difference colours, `width` px wide (on as many rows of `height` px as
    it needs): a swatch of ONLY_A "only in <A>", of ONLY_B "only in <B>", and the grey -> yellow ramp "in both:
    orientation turned 0 .. 90 deg". -> uint8 RGB."""
    font, size = cv2.FONT_HERSHEY_SIMPLEX, 0.42
    ramp = _angle_colour(np.linspace(0.0, 90.0, 60)).astype(np.uint8)  # [60, 3]
    items = [
        (np.array([ONLY_A], np.uint8), f"only in {titles[0]}"),
        (np.array([ONLY_B], np.uint8), f"only in {titles[1]}"),
        (ramp, "in both: orientation turned 0 deg (grey) .. 90 deg (yellow)"),
    ]
    placed: list[list[tuple[int, np.ndarray, str]]] = [[]]
    x = 6
    for colours, text in items:
        swatch_w = 22 if len(colours) == 1 else 60
        w = swatch_w + 6 + cv2.getTextSize(text, font, size, 1)[0][0]
        if placed[-1] and x + w > width - 4:
            placed.append([])
            x = 6
        placed[-1].append((x, colours, text))
        x += w + 18
    bar = np.empty((height * len(placed), width, 3), dtype=np.uint8)
    bar[:] = LEGEND_BACKGROUND
    for r, row in enumerate(placed):
        y = r * height
        for x, colours, text in row:
            swatch_w = 22 if len(colours) == 1 else 60
            x1 = min(x + swatch_w, width)
            strip = np.repeat(colours, -(-swatch_w // len(colours)), axis=0)[: x1 - x]
            bar[y + 6 : y + height - 6, x:x1] = strip[None]
            cv2.putText(bar, text, (x + swatch_w + 6, y + height - 9), font, size, _LEGEND_TEXT, 1, cv2.LINE_AA)
    return bar
