"""Multi-view captures on disk: what a real wrist camera session (or `hairbot perceive --save-views`) leaves
for `hairbot perceive --from DIR`.

Layout of a capture folder:

    views.json                 {"format": "hairbot.Capture", "version": 1, "views": [VIEW, ...]}
    <name>_rgb.png             8-bit RGB
    <name>_depth.png           16-bit depth in millimetres, 0 = no measurement (the RealSense convention,
                               depth scale 0.001)
    <name>_mask.png            8-bit hair mask, nonzero = hair

VIEW = {"name": str, "rgb": file, "depth": file, "mask": file,
        "intrinsics": {"width", "height", "fx", "fy", "cx", "cy"} (px), "T_head_cam": [4 x 4] (camera optical
        frame, OpenCV convention, to the head frame; m)}.
Loading checks the file structure (`HairFileError` naming the file); the views' own checks (`View.validate`)
run in the estimator, so their errors name the view.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from hairbot.errors import HairFileError
from hairbot.perception.cameras import Intrinsics, View

FORMAT = "hairbot.Capture"
"""Value of views.json's `format` entry."""
VERSION = 1
"""Version of the layout."""
DEPTH_SCALE_M = 0.001
"""Metres per depth unit of the depth PNGs."""


def save_views(views: Sequence[View], folder: str | Path) -> Path:
    """Write views into `folder` (created) in the layout above; returns views.json's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for v in views:
        files = {kind: f"{v.name}_{kind}.png" for kind in ("rgb", "depth", "mask")}
        depth = np.where(np.isfinite(v.depth) & (v.depth > 0), v.depth, 0.0) / DEPTH_SCALE_M
        _write(folder / files["rgb"], cv2.cvtColor(np.ascontiguousarray(v.rgb), cv2.COLOR_RGB2BGR))
        _write(folder / files["depth"], np.clip(np.round(depth), 0, 65535).astype(np.uint16))
        _write(folder / files["mask"], (np.asarray(v.mask, bool) * 255).astype(np.uint8))
        K = v.intrinsics
        entries.append(
            {
                "name": v.name,
                **files,
                "intrinsics": {"width": K.width, "height": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy},
                "T_head_cam": np.asarray(v.T_head_cam, dtype=float).tolist(),
            }
        )
    path = folder / "views.json"
    path.write_text(json.dumps({"format": FORMAT, "version": VERSION, "views": entries}, indent=1) + "\n")
    return path


def _write(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise HairFileError(path, "could not be written")


def load_views(folder: str | Path) -> list[View]:
    """Read a capture folder (layout above). Raises `HairFileError` naming the file that is missing, unreadable
    or of the wrong kind."""
    folder = Path(folder)
    index = folder / "views.json"
    try:
        data = json.loads(index.read_text())
    except FileNotFoundError:
        raise HairFileError(index, "no such file (a capture folder holds views.json and the view images)") from None
    except (OSError, ValueError) as exc:
        raise HairFileError(index, f"not a readable JSON file ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise HairFileError(index, f"expected format {FORMAT!r}, found {found!r}")
    if data.get("version") != VERSION:
        raise HairFileError(index, f"expected version {VERSION}, found {data.get('version')!r}")
    entries = data.get("views")
    if not isinstance(entries, list) or not entries:
        raise HairFileError(index, "expected a non-empty list 'views'")
    views = []
    for i, e in enumerate(entries):
        where = f"views[{i}]"
        try:
            name = str(e["name"])
            K = e["intrinsics"]
            intrinsics = Intrinsics(
                width=int(K["width"]), height=int(K["height"]), fx=float(K["fx"]), fy=float(K["fy"]),
                cx=float(K["cx"]), cy=float(K["cy"]),
            )  # fmt: skip
            T = np.asarray(e["T_head_cam"], dtype=np.float64)
            files = {kind: folder / str(e[kind]) for kind in ("rgb", "depth", "mask")}
        except (KeyError, TypeError, ValueError) as exc:
            raise HairFileError(index, f"{where}: missing or malformed entry ({type(exc).__name__}: {exc})") from None
        rgb = _read(files["rgb"], cv2.IMREAD_COLOR, np.uint8, 3)
        depth = _read(files["depth"], cv2.IMREAD_UNCHANGED, np.uint16, 2)
        mask = _read(files["mask"], cv2.IMREAD_GRAYSCALE, np.uint8, 2)
        views.append(
            View(
                name=name,
                rgb=cv2.cvtColor(rgb, cv2.COLOR_BGR2RGB),
                depth=(depth.astype(np.float32) * DEPTH_SCALE_M),
                mask=mask > 0,
                intrinsics=intrinsics,
                T_head_cam=T,
            )
        )
    return views


def _read(path: Path, flags: int, dtype: type, ndim: int) -> np.ndarray:
    if not path.is_file():
        raise HairFileError(path, "no such file")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise HairFileError(path, "not a readable image")
    if image.dtype != dtype or image.ndim != ndim:
        kind = {np.uint16: "16-bit single-channel (depth in mm)", np.uint8: "8-bit"}[dtype]
        raise HairFileError(path, f"expected a {kind} image, found {image.dtype} with shape {image.shape}")
    return image
