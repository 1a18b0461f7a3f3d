"""Quick images of strands on the mannequin head: orthographic views drawn with OpenCV.

`render_strands` draws one view; `render_views` tiles several with labels (the simulator's before/after
PNGs); `tile` lays out a contact sheet; `save_png` writes one. Over a view, `draw_path` draws a polyline of
head-frame points (a comb's tip path), `draw_tool` the comb at one pose, and `label` writes text;
`add_title` puts a text bar above an image and `legend` draws a row of colour swatches with their meaning.
Images are uint8 RGB [H, W, 3].

Every view is a right-handed orthographic camera looking at the head centre, z up:
front looks along -y (at the face), back along +y, side along -x (from the +x side; the face is on the
right), top along -z (the face at the top of the image). The world window of each view is fixed (not fitted
to the hair), so images of the same style before and after a stroke line up pixel for pixel.

The head is splatted from the head mesh's vertices into a coarse depth buffer, resized and Lambert-shaded;
hair segments are drawn antialiased, far to near (painter's order), and a segment behind the head's visible
surface is hidden.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Literal

import cv2
import numpy as np

from hairbot.errors import ConfigError
from hairbot.files import save_png  # noqa: F401  (re-exported: the renders are saved with it)
from hairbot.hair.strands import Strands
from hairbot.head import default_head
from hairbot.stroke import TOOL_LENGTH_M, TOOL_RADIUS_M

View = Literal["front", "side", "back", "top"]
ColorBy = Literal["orientation", "root", "depth", "hair"]

VIEWS: tuple[str, ...] = ("front", "side", "back", "top")
COLOR_MODES: tuple[str, ...] = ("orientation", "root", "depth", "hair")

# Camera axes per view: rows are image-right, image-up and toward-the-camera, in the head frame.
_AXES = {
    "front": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
    "back": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "side": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
    "top": np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
}
_WINDOWS = {  # (right min, right max, up min, up max), m: the head plus hair to ~45 cm below the crown
    "front": (-0.21, 0.21, -0.37, 0.165),
    "back": (-0.21, 0.21, -0.37, 0.165),
    "side": (-0.21, 0.21, -0.37, 0.165),
    "top": (-0.21, 0.21, -0.21, 0.21),
}
_SKIN = np.array([232.0, 196.0, 170.0])
_HAIR = np.array([92.0, 58.0, 34.0])
_LIGHT = np.array([0.35, 0.45, 0.82]) / np.linalg.norm([0.35, 0.45, 0.82])  # in camera axes
_BEHIND_HEAD_M = 0.002
"""A hair segment this far behind the head's visible surface is hidden."""
PATH_COLOR = (20, 110, 235)
"""Default colour of `draw_path` (a comb's tip path): blue, unlike hair and skin."""
TOOL_COLOR = (70, 70, 78)
"""Default colour of `draw_tool` (the comb)."""


def render_strands(
    strands: Strands | np.ndarray,
    *,
    view: View = "front",
    size: tuple[int, int] = (320, 400),
    color_by: ColorBy | np.ndarray = "hair",
    head: bool = True,
    background: tuple[int, int, int] = (250, 250, 250),
    thickness: int = 1,
) -> np.ndarray:
    """One orthographic view of the strands (Strands or an array [S, N, 3] m in the head frame).

    size: (width, height) px. color_by: "hair" (brown, shaded by depth), "orientation" (|tangent| xyz as RGB:
    a line's colour, the same for v and -v), "root" (root position as RGB, to follow strands across images),
    "depth" (near light, far dark), or an array of per-strand colours [S, 3] (floats in 0..1 or uint8).
    head: draw the mannequin and hide the hair behind it. Returns uint8 RGB [height, width, 3].
    """
    positions = _positions(strands)
    axes, (w, h), scale, origin = _camera(view, size)
    image = np.empty((h, w, 3), dtype=np.uint8)
    image[:] = np.asarray(background, dtype=np.uint8)
    head_depth = None
    if head:
        shade, head_depth = _head_layer(view, (w, h))
        mask = np.isfinite(head_depth)
        image[mask] = np.clip(_SKIN * shade[mask, None], 0, 255).astype(np.uint8)
    cam = positions.astype(np.float64) @ axes.T  # [S, N, 3]: right, up, toward camera
    px = np.stack([(cam[..., 0] - origin[0]) * scale, (origin[1] - cam[..., 1]) * scale], axis=-1)  # [S, N, 2]
    colors = _segment_colors(positions, cam, color_by)  # [S, N-1, 3] uint8
    a, b = px[:, :-1].reshape(-1, 2), px[:, 1:].reshape(-1, 2)
    depth = 0.5 * (cam[:, :-1, 2] + cam[:, 1:, 2]).reshape(-1)
    colors = colors.reshape(-1, 3)
    keep = np.ones(len(depth), dtype=bool)
    if head_depth is not None:
        mid = np.clip(np.round(0.5 * (a + b)).astype(np.int64), 0, [w - 1, h - 1])
        keep = ~(depth < head_depth[mid[:, 1], mid[:, 0]] - _BEHIND_HEAD_M)
    order = np.flatnonzero(keep)[np.argsort(depth[keep], kind="stable")]
    shift = 4  # sub-pixel precision of cv2.line: 1/16 px
    a16 = np.round(a * (1 << shift)).astype(np.int64)
    b16 = np.round(b * (1 << shift)).astype(np.int64)
    for i in order:
        cv2.line(
            image,
            (int(a16[i, 0]), int(a16[i, 1])),
            (int(b16[i, 0]), int(b16[i, 1])),
            tuple(int(c) for c in colors[i]),
            thickness,
            cv2.LINE_AA,
            shift,
        )
    return image


def render_views(
    strands: Strands | np.ndarray,
    *,
    views: Sequence[View] = ("front", "side", "back"),
    size: tuple[int, int] = (240, 300),
    color_by: ColorBy | np.ndarray = "hair",
    head: bool = True,
    title: str | None = None,
) -> np.ndarray:
    """Several views side by side, each labelled with its name, under an optional title line. RGB uint8."""
    if len(views) == 0:
        raise ConfigError("views must name at least one view, received none")
    panels = []
    for v in views:
        panel = render_strands(strands, view=v, size=size, color_by=color_by, head=head)
        _label(panel, v, (6, 16), 0.45)
        panels.append(panel)
    row = np.concatenate(panels, axis=1)
    if title is None:
        return row
    bar = np.full((24, row.shape[1], 3), 255, dtype=np.uint8)
    _label(bar, title, (6, 17), 0.5)
    return np.concatenate([bar, row], axis=0)


def tile(images: Sequence[np.ndarray], columns: int, *, gap: int = 4, background: int = 255) -> np.ndarray:
    """Lay images out in a grid, row-major, `columns` wide, `gap` px apart. RGB uint8."""
    if len(images) == 0 or columns < 1:
        raise ConfigError(f"tile needs at least one image and columns >= 1, received {len(images)} and {columns}")
    h = max(im.shape[0] for im in images)
    w = max(im.shape[1] for im in images)
    rows = -(-len(images) // columns)
    sheet = np.full((rows * h + (rows + 1) * gap, columns * w + (columns + 1) * gap, 3), background, np.uint8)
    for k, im in enumerate(images):
        r, c = divmod(k, columns)
        y, x = gap + r * (h + gap), gap + c * (w + gap)
        sheet[y : y + im.shape[0], x : x + im.shape[1]] = im
    return sheet


def project(points: np.ndarray, *, view: View, size: tuple[int, int]) -> np.ndarray:
    """Head-frame points [..., 3] m -> pixel coordinates [..., 2] (x right, y down, floats) in an image of
    `size` (width, height) drawn by `render_strands` with the same view."""
    axes, _, scale, origin = _camera(view, size)
    cam = np.asarray(points, dtype=np.float64) @ axes.T
    return np.stack([(cam[..., 0] - origin[0]) * scale, (origin[1] - cam[..., 1]) * scale], axis=-1)


def draw_path(
    image: np.ndarray,
    points: np.ndarray,
    *,
    view: View,
    color: tuple[int, int, int] = PATH_COLOR,
    thickness: int = 2,
    arrow: bool = True,
) -> np.ndarray:
    """Draw a polyline of head-frame points [P, 3] m over a `render_strands` image of the same view, in place
    (on top of everything): a white halo under it, a dot at the first point and, with `arrow`, an arrow head at
    the last (the direction of travel). Returns the image."""
    px = project(np.asarray(points, dtype=np.float64).reshape(-1, 3), view=view, size=_size(image))
    if len(px) == 0:
        return image
    pts = np.round(px * 16).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(image, [pts], False, (255, 255, 255), thickness + 2, cv2.LINE_AA, 4)
    cv2.polylines(image, [pts], False, tuple(int(c) for c in color), thickness, cv2.LINE_AA, 4)
    start = tuple(int(v) for v in np.round(px[0]))
    cv2.circle(image, start, thickness + 3, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, start, thickness + 2, tuple(int(c) for c in color), -1, cv2.LINE_AA)
    if arrow and len(px) > 1:
        # Back from the last point by ~12 px along the path, so the head sits on the path's last stretch.
        seg = np.linalg.norm(np.diff(px, axis=0), axis=1)
        back = np.concatenate([[0.0], np.cumsum(seg[::-1])])  # arc length from the end
        k = int(np.searchsorted(back, 12.0))
        if k < len(back) and back[-1] > 1.0:
            tail = px[::-1][min(k, len(px) - 1)]
            tip = px[-1]
            cv2.arrowedLine(
                image,
                tuple(int(v) for v in np.round(tail)),
                tuple(int(v) for v in np.round(tip)),
                tuple(int(c) for c in color),
                thickness + 1,
                cv2.LINE_AA,
                0,
                0.9,
            )
    return image


def draw_tool(
    image: np.ndarray,
    tip: np.ndarray,
    axis: np.ndarray,
    *,
    view: View,
    length: float = TOOL_LENGTH_M,
    radius: float = TOOL_RADIUS_M,
    color: tuple[int, int, int] = TOOL_COLOR,
) -> np.ndarray:
    """Draw the comb (a capsule from `tip` [3] m along the unit `axis` [3], toward the flange, `length` m long,
    `radius` m thick) over a `render_strands` image of the same view, in place, on top. Returns the image."""
    tip = np.asarray(tip, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    ends = project(
        np.stack([tip, tip + axis / max(np.linalg.norm(axis), 1e-12) * length]), view=view, size=_size(image)
    )
    _, _, scale, _ = _camera(view, _size(image))
    width = max(3, int(round(2 * radius * scale)))
    a, b = (tuple(int(v) for v in np.round(p)) for p in ends)
    cv2.line(image, a, b, (255, 255, 255), width + 2, cv2.LINE_AA)
    cv2.line(image, a, b, tuple(int(c) for c in color), width, cv2.LINE_AA)
    cv2.circle(image, a, width // 2 + 2, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, a, width // 2 + 1, (225, 40, 40), -1, cv2.LINE_AA)  # the tip: red
    return image


def label(image: np.ndarray, text: str, org: tuple[int, int] = (6, 16), scale: float = 0.45) -> np.ndarray:
    """Write `text` (dark, with a white outline) at pixel `org` (left, baseline), in place. Returns the image."""
    _label(image, text, org, scale)
    return image


def add_title(image: np.ndarray, text: str, *, height: int = 24, scale: float = 0.5) -> np.ndarray:
    """The image under a white bar `height` px tall holding `text` (its font shrunk to fit the width). RGB uint8
    (a new image)."""
    bar = np.full((height, image.shape[1], 3), 255, dtype=np.uint8)
    width = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0]
    if width > image.shape[1] - 10:
        scale *= (image.shape[1] - 10) / width
    _label(bar, text, (6, height - 7), scale)
    return np.concatenate([bar, image], axis=0)


def legend(
    items: Sequence[tuple[tuple[int, int, int], str]], width: int, *, height: int = 26, scale: float = 0.42
) -> np.ndarray:
    """A white bar `width` px wide: for each (colour, text) a filled swatch and its text, left to right, on as
    many rows of `height` px as they need."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    rows: list[list[tuple[int, tuple[int, int, int], str]]] = [[]]
    x = 8
    for color, text in items:
        w = 28 + cv2.getTextSize(text, font, scale, 1)[0][0]
        if rows[-1] and x + w > width - 4:
            rows.append([])
            x = 8
        rows[-1].append((x, color, text))
        x += w + 18
    bar = np.full((height * len(rows), width, 3), 255, dtype=np.uint8)
    for r, row in enumerate(rows):
        y = r * height
        for x, color, text in row:
            cv2.rectangle(bar, (x, y + 6), (x + 22, y + height - 7), tuple(int(c) for c in color), -1)
            cv2.rectangle(bar, (x, y + 6), (x + 22, y + height - 7), (60, 60, 60), 1)
            cv2.putText(bar, text, (x + 28, y + height - 9), font, scale, (30, 30, 30), 1, cv2.LINE_AA)
    return bar


def _size(image: np.ndarray) -> tuple[int, int]:
    return int(image.shape[1]), int(image.shape[0])


# ---------------------------------------------------------------------------------------------------------
def _positions(strands: Strands | np.ndarray) -> np.ndarray:
    if isinstance(strands, Strands):
        return strands.positions
    p = np.asarray(strands)
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] < 2 or not np.isfinite(p).all():
        raise ConfigError(f"expected Strands or a finite array [S, N>=2, 3], received shape {p.shape}")
    return p


def _camera(view: str, size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int], float, np.ndarray]:
    """(axes [3, 3], (w, h), px per m, window corner (right, up) at pixel (0, 0))."""
    if view not in _AXES:
        raise ConfigError(f"view must be one of {', '.join(VIEWS)}, received {view!r}")
    w, h = (int(v) for v in size)
    if w < 16 or h < 16:
        raise ConfigError(f"size must be at least (16, 16) px, received {size!r}")
    r0, r1, u0, u1 = _WINDOWS[view]
    scale = min(w / (r1 - r0), h / (u1 - u0))
    centre = np.array([0.5 * (r0 + r1), 0.5 * (u0 + u1)])
    origin = np.array([centre[0] - 0.5 * w / scale, centre[1] + 0.5 * h / scale])
    return _AXES[view], (w, h), scale, origin


@functools.lru_cache(maxsize=16)
def _head_layer(view: str, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(Lambert shade [h, w] in 0..1, depth toward the camera [h, w] m, -inf where no head).

    The mesh vertices are splatted, nearest wins, into a buffer coarse enough (1.5 vertex spacings per pixel)
    that the near surface has no holes for the far one to show through, then resized to the image.
    """
    head = default_head()
    axes, (w, h), scale, origin = _camera(view, size)
    normals = _vertex_normals()
    spacing = _vertex_spacing()
    coarse = min(scale, 1.0 / (1.5 * spacing))  # px per m of the splat buffer
    cw, ch = max(2, int(np.ceil(w * coarse / scale))), max(2, int(np.ceil(h * coarse / scale)))
    cam = head.vertices.astype(np.float64) @ axes.T
    shade_v = 0.35 + 0.65 * np.clip((normals @ axes.T) @ _LIGHT, 0.0, 1.0)
    col = np.floor((cam[:, 0] - origin[0]) * coarse).astype(np.int64)
    row = np.floor((origin[1] - cam[:, 1]) * coarse).astype(np.int64)
    inside = (col >= 0) & (col < cw) & (row >= 0) & (row < ch)
    pix = row[inside] * cw + col[inside]
    depth_v, shade_in = cam[inside, 2], shade_v[inside]
    order = np.lexsort((depth_v, pix))  # by pixel, then depth: the last of each pixel is the nearest
    last = np.r_[pix[order][1:] != pix[order][:-1], True]
    hit = np.zeros(ch * cw, dtype=np.float32)
    depth = np.zeros(ch * cw, dtype=np.float32)
    shade = np.zeros(ch * cw, dtype=np.float32)
    hit[pix[order][last]] = 1.0
    depth[pix[order][last]] = depth_v[order][last]
    shade[pix[order][last]] = shade_in[order][last]
    # Resize to the image: the coarse buffer covers (cw, ch) px at `coarse`, i.e. (cw, ch) * scale / coarse px.
    full = (int(round(cw * scale / coarse)), int(round(ch * scale / coarse)))
    up = [cv2.resize(a.reshape(ch, cw), full, interpolation=cv2.INTER_LINEAR)[:h, :w] for a in (hit, depth, shade)]
    inside_head = up[0] > 0.5
    weight = np.maximum(up[0], 1e-6)
    depth_img = np.where(inside_head, up[1] / weight, -np.inf)  # undo the blend with empty (zero) pixels
    shade_img = np.where(inside_head, up[2] / weight, 0.0)
    return shade_img, depth_img


@functools.cache
def _vertex_normals() -> np.ndarray:
    """[V, 3] unit outward normals of the head mesh (area-weighted face normals)."""
    head = default_head()
    tri = head.vertices[head.faces].astype(np.float64)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros((len(head.vertices), 3))
    for k in range(3):
        np.add.at(normals, head.faces[:, k], face_n)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


@functools.cache
def _vertex_spacing() -> float:
    """Median edge length of the head mesh, m."""
    head = default_head()
    tri = head.vertices[head.faces].astype(np.float64)
    return float(np.median(np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1)))


def _segment_colors(positions: np.ndarray, cam: np.ndarray, color_by: str | np.ndarray) -> np.ndarray:
    """[S, N-1, 3] uint8 colour of every segment."""
    s, n, _ = positions.shape
    depth = 0.5 * (cam[:, :-1, 2] + cam[:, 1:, 2])
    near = np.clip((depth + 0.12) / 0.24, 0.0, 1.0)[..., None]  # 0 at the far side of the head, 1 at the near
    if isinstance(color_by, np.ndarray) or not isinstance(color_by, str):
        c = np.asarray(color_by)
        if c.shape != (s, 3):
            raise ConfigError(f"per-strand colours must be [S={s}, 3], received shape {c.shape}")
        rgb = c.astype(np.float64) / (255.0 if c.dtype == np.uint8 else 1.0)
        out = np.broadcast_to(rgb[:, None] * 255.0, (s, n - 1, 3))
    elif color_by == "hair":
        tone = 0.8 + 0.4 * ((np.arange(s) * 0.618034) % 1.0)  # per-strand variation, deterministic
        out = _HAIR * tone[:, None, None] * (0.6 + 0.8 * near)
    elif color_by == "orientation":
        seg = np.diff(positions.astype(np.float64), axis=1)
        t = np.abs(seg) / np.maximum(np.linalg.norm(seg, axis=-1, keepdims=True), 1e-12)
        out = 255.0 * t * (0.55 + 0.45 * near)
    elif color_by == "root":
        r = positions[:, 0].astype(np.float64)
        rgb = (r - r.min(axis=0)) / np.maximum(np.ptp(r, axis=0), 1e-9)
        out = np.broadcast_to(255.0 * (0.15 + 0.85 * rgb)[:, None], (s, n - 1, 3)) * (0.6 + 0.4 * near)
    elif color_by == "depth":
        out = np.broadcast_to(np.array([40.0, 40.0, 40.0]) + 190.0 * near, (s, n - 1, 3))
    else:
        raise ConfigError(f"color_by must be one of {', '.join(COLOR_MODES)} or an [S, 3] array, received {color_by!r}")
    return np.clip(out, 0, 255).astype(np.uint8)


def _label(image: np.ndarray, text: str, org: tuple[int, int], scale: float) -> None:
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 3, cv2.LINE_AA)
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (30, 30, 30), 1, cv2.LINE_AA)
