"""Writing files so that a crash never leaves a half-written one: a temporary file in the same folder, flushed
to disk, then renamed over the target. PNG images go through the same path. And reading a JSON object from an
option's value (inline or a file), with one-line errors."""

from __future__ import annotations

import json
import os
import socket
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from hairbot.errors import ConfigError, HairFileError


def atomic_write(path: str | Path, write: Callable[[BinaryIO], None]) -> Path:
    """Call `write(f)` on a temporary binary file beside `path`, fsync it and rename it to `path` (parent
    folders created). On any error the target is left as it was and the temporary file is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{socket.gethostname()}-{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB uint8 image [H, W, 3] as PNG, atomically (parent folders created)."""
    import cv2

    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ConfigError(f"save_png: expected an RGB uint8 image [H, W, 3], got {image.dtype} {image.shape}")
    ok, data = cv2.imencode(".png", np.ascontiguousarray(image[..., ::-1]))
    if not ok:
        raise HairFileError(path, "PNG encoding failed")
    return atomic_write(path, lambda f: f.write(data.tobytes()))


def read_json_object(text: str, option: str, fields: str) -> dict:
    """A JSON object from an option's value (a command's `--config`): inline JSON (starting with '{') or the
    path of a JSON file; anything else raises ConfigError naming `option` and what was expected (`fields`, e.g.
    "GenerateConfig fields")."""
    text = str(text).strip()
    if text.startswith("{"):
        source, body = "inline JSON", text
    else:
        path = Path(text)
        if not path.is_file():
            raise ConfigError(f"{option} {text!r}: expected inline JSON or a JSON file of {fields}")
        try:
            source, body = str(path), path.read_text()
        except OSError as exc:
            raise ConfigError(f"{option} {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        value = json.loads(body)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{option} {source}: not valid JSON ({exc})") from None
    if not isinstance(value, dict):
        raise ConfigError(f"{option} {source}: expected a JSON object of {fields}, got {type(value).__name__}")
    return value
