"""Hair geometry: the `Strands` container, hair files, procedural hairstyle presets and quick renders."""

from hairbot.hair.io import load_hair, save_hair
from hairbot.hair.procedural import HairstyleConfig, generate_hairstyle
from hairbot.hair.strands import InvalidStrands, Strands, preprocess
from hairbot.hair.styles import (
    STYLE_NAMES,
    TRAIN_STYLES,
    UNSEEN_STYLES,
    make_hairstyle,
    style_config,
)

__all__ = [
    "STYLE_NAMES",
    "TRAIN_STYLES",
    "UNSEEN_STYLES",
    "HairstyleConfig",
    "InvalidStrands",
    "Strands",
    "generate_hairstyle",
    "load_hair",
    "make_hairstyle",
    "preprocess",
    "render_strands",
    "render_views",
    "save_hair",
    "save_png",
    "style_config",
]

_RENDER = ("render_strands", "render_views", "save_png")


def __getattr__(name: str):
    # The renders need OpenCV; importing it only when asked keeps the geometry usable where OpenCV is not
    # installed (e.g. a GPU machine running only the simulator).
    if name in _RENDER:
        from hairbot.hair import render

        return getattr(render, name)
    raise AttributeError(f"module 'hairbot.hair' has no attribute {name!r}")
