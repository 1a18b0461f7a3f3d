"""Named hairstyle presets, in two fixed splits: 10 TRAIN styles and 7 UNSEEN styles.

The paper trains the dynamics model on some hairstyles and evaluates closed-loop styling on hairstyles it has
never seen. Here the unseen styles differ in kind, not just in numbers, from every training style: a pixie
combed forward, ringlet and tight curls, an asymmetric cut, a full fringe on long hair, an A-line bob, waves
swept back. Each preset is a function returning its `HairstyleConfig`; `style_config(name, ...)` looks one up
by name and sets the size, `make_hairstyle` grows it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from hairbot.errors import ConfigError
from hairbot.hair.procedural import HairstyleConfig, generate_hairstyle
from hairbot.hair.strands import Strands

Split = Literal["train", "unseen"]


# ---------------------------------------------------------------------------------------------------------
# Training styles.
def long_straight_middle() -> HairstyleConfig:
    """Long straight hair, middle part, falling to the chest."""
    return HairstyleConfig(name="long_straight_middle", length=0.36, parting="middle", droop=2.0, twist_gap=12)


def long_straight_side() -> HairstyleConfig:
    """Long straight hair with a side part."""
    return HairstyleConfig(
        name="long_straight_side", length=0.34, parting="side", part_x=0.035, droop=2.0, twist_gap=14
    )


def medium_side_part() -> HairstyleConfig:
    """Collar-length hair, side part, slightly layered."""
    return HairstyleConfig(
        name="medium_side_part", length=0.2, parting="side", part_x=-0.03, droop=1.5, layering=0.25, twist_gap=16
    )


def short_crop() -> HairstyleConfig:
    """Short straight crop combed to the side from a side part."""
    return HairstyleConfig(
        name="short_crop",
        length=0.06,
        length_variation=0.12,
        parting="side",
        part_x=0.03,
        lift=0.012,
        droop=0.6,
        volume=0.004,
        noise=0.15,
        twist_gap=10,
    )


def bob_fringe() -> HairstyleConfig:
    """Chin-length bob cut level all round, with a full fringe."""
    return HairstyleConfig(
        name="bob_fringe",
        length=0.24,
        droop=2.0,
        cut_height=-0.075,
        fringe_length=0.09,
        fringe_coverage=0.85,
        volume=0.01,
        twist_gap=18,
    )


def wavy_medium() -> HairstyleConfig:
    """Shoulder-length soft waves, middle part."""
    return HairstyleConfig(
        name="wavy_medium",
        length=0.26,
        parting="middle",
        droop=1.8,
        curl_radius=0.006,
        curl_pitch=0.08,
        clumps=120,
        clump_strength=0.6,
        volume=0.01,
        twist_gap=20,
    )


def curly_long() -> HairstyleConfig:
    """Long loose curls gathered in ringlets."""
    return HairstyleConfig(
        name="curly_long",
        length=0.3,
        parting="side",
        part_x=0.025,
        droop=1.6,
        curl_radius=0.011,
        curl_pitch=0.03,
        clumps=160,
        clump_strength=0.75,
        volume=0.014,
        twist_gap=26,
    )


def ponytail() -> HairstyleConfig:
    """Hair pulled back over the scalp into a mid-height ponytail."""
    return HairstyleConfig(
        name="ponytail",
        length=0.36,
        comb="ponytail",
        comb_strength=2.0,
        lift=0.008,
        droop=1.5,
        volume=0.004,
        noise=0.08,
        twist_gap=22,
    )


def swept_back() -> HairstyleConfig:
    """Medium hair swept straight back from the forehead."""
    return HairstyleConfig(
        name="swept_back",
        length=0.16,
        comb="back",
        comb_strength=1.5,
        lift=0.015,
        droop=1.2,
        volume=0.008,
        twist_gap=15,
    )


def layered_shoulder() -> HairstyleConfig:
    """Shoulder-length layers: the crown much shorter than the nape, side part."""
    return HairstyleConfig(
        name="layered_shoulder",
        length=0.3,
        parting="side",
        part_x=0.03,
        droop=1.8,
        layering=0.55,
        volume=0.012,
        noise=0.2,
        twist_gap=17,
    )


# ---------------------------------------------------------------------------------------------------------
# Unseen styles: each differs in kind from the training set.
def pixie() -> HairstyleConfig:
    """Very short, combed forward onto the forehead, textured."""
    return HairstyleConfig(
        name="pixie",
        length=0.07,
        comb="forward",
        comb_strength=1.4,
        lift=0.01,
        droop=0.5,
        volume=0.005,
        noise=0.3,
        layering=0.2,
        twist_gap=11,
    )


def curly_bob() -> HairstyleConfig:
    """Chin-length bob of tight ringlets."""
    return HairstyleConfig(
        name="curly_bob",
        length=0.2,
        droop=1.2,
        cut_height=-0.06,
        curl_radius=0.008,
        curl_pitch=0.02,
        clumps=180,
        clump_strength=0.8,
        volume=0.016,
        twist_gap=28,
    )


def asymmetric_long() -> HairstyleConfig:
    """Deep side part, one side much longer than the other."""
    return HairstyleConfig(
        name="asymmetric_long", length=0.28, parting="side", part_x=0.05, droop=2.0, asymmetry=0.6, twist_gap=19
    )


def long_blunt_fringe() -> HairstyleConfig:
    """Long straight hair with a blunt full fringe to the brows."""
    return HairstyleConfig(
        name="long_blunt_fringe",
        length=0.38,
        droop=2.2,
        fringe_length=0.11,
        fringe_coverage=1.0,
        noise=0.1,
        twist_gap=13,
    )


def tight_curls() -> HairstyleConfig:
    """Short, voluminous tight coils standing off the scalp."""
    return HairstyleConfig(
        name="tight_curls",
        length=0.11,
        lift=0.04,
        droop=0.4,
        curl_radius=0.005,
        curl_pitch=0.011,
        volume=0.025,
        noise=0.3,
        twist_gap=30,
    )


def a_line_bob() -> HairstyleConfig:
    """Bob cut on a slant: short at the nape, long at the front; side part."""
    return HairstyleConfig(
        name="a_line_bob",
        length=0.26,
        parting="side",
        part_x=-0.035,
        droop=2.0,
        cut_height=-0.085,
        cut_slope=-0.45,
        volume=0.01,
        twist_gap=21,
    )


def wavy_swept_back() -> HairstyleConfig:
    """Long waves swept back from the face, no part."""
    return HairstyleConfig(
        name="wavy_swept_back",
        length=0.3,
        comb="back",
        comb_strength=1.5,
        droop=1.8,
        curl_radius=0.007,
        curl_pitch=0.08,
        clumps=100,
        clump_strength=0.6,
        volume=0.01,
        twist_gap=24,
    )


# ---------------------------------------------------------------------------------------------------------
_TRAIN: tuple[Callable[[], HairstyleConfig], ...] = (
    long_straight_middle,
    long_straight_side,
    medium_side_part,
    short_crop,
    bob_fringe,
    wavy_medium,
    curly_long,
    ponytail,
    swept_back,
    layered_shoulder,
)
_UNSEEN: tuple[Callable[[], HairstyleConfig], ...] = (
    pixie,
    curly_bob,
    asymmetric_long,
    long_blunt_fringe,
    tight_curls,
    a_line_bob,
    wavy_swept_back,
)
_PRESETS = {f.__name__: f for f in _TRAIN + _UNSEEN}

TRAIN_STYLES: tuple[str, ...] = tuple(f.__name__ for f in _TRAIN)
"""Styles the dynamics model may be trained on."""
UNSEEN_STYLES: tuple[str, ...] = tuple(f.__name__ for f in _UNSEEN)
"""Styles held out for evaluation on unseen hairstyles."""
STYLE_NAMES: tuple[str, ...] = TRAIN_STYLES + UNSEEN_STYLES
"""Every preset, training styles first."""


def style_split(name: str) -> Split:
    """ "train" or "unseen" for a preset name."""
    _preset(name)
    return "train" if name in TRAIN_STYLES else "unseen"


def style_description(name: str) -> str:
    """One-line description of a preset."""
    return (_preset(name).__doc__ or "").strip()


def style_config(name: str, *, num_strands: int = 2000, num_vertices: int = 100, seed: int = 0) -> HairstyleConfig:
    """The preset's `HairstyleConfig` at the given size and seed (validated).

    Presets are tuned at paper scale (2000 x 100). Clump counts scale with num_strands, so a clump keeps about
    as many strands at any size. Where num_vertices is too few to draw a preset's curl (fewer than
    SEGMENTS_PER_CURL segments per turn), the pitch is lengthened to the finest that can be drawn, with the
    radius kept: at cpu-small size (32 vertices) curls become waves.
    """
    cfg = _preset(name)()
    cfg.num_strands, cfg.num_vertices, cfg.seed = num_strands, num_vertices, seed
    if cfg.clumps:
        cfg.clumps = int(min(num_strands, max(1, round(cfg.clumps * num_strands / 2000))))
    if cfg.curl_radius > 0.0:
        cfg.curl_pitch = max(cfg.curl_pitch, cfg.finest_curl_pitch())
    cfg.validate()
    return cfg


def make_hairstyle(name: str, num_strands: int = 2000, num_vertices: int = 100, seed: int = 0) -> Strands:
    """Grow the named preset: `generate_hairstyle(style_config(name, ...))`."""
    return generate_hairstyle(style_config(name, num_strands=num_strands, num_vertices=num_vertices, seed=seed))


def _preset(name: str) -> Callable[[], HairstyleConfig]:
    if name not in _PRESETS:
        raise ConfigError(f"unknown hairstyle {name!r}; valid names: {', '.join(STYLE_NAMES)}")
    return _PRESETS[name]
