"""The state estimator: views -> checks -> 2D orientation maps -> lifted oriented points -> `HairState`.

`estimate_state(views, config)` validates every view (`View.validate`: a bad input raises `ViewError` naming
the view), then screens image quality: a view whose hair is mostly saturated or that is blurred is reported in
`PerceptionResult.skipped` with the reason and left out, not silently used. Blur is measured at the scale the
orientation filters work at: the fine-detail ratio mean|I - G_1 * I| / mean|I - G_3 * I| over the hair mask
(G_s a Gaussian of s px) is about 0.45-0.6 on sharp renders of every preset style and falls below 0.33 under a
1 px blur. The orientation maps run on OpenCV or, with `backend="torch"`, batched on a torch device.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from hairbot.errors import ConfigError
from hairbot.perception.cameras import View
from hairbot.perception.exceptions import PerceptionError
from hairbot.perception.lifting import LiftConfig, OrientedPoints, lift, points_to_state
from hairbot.perception.orientation import (
    OrientationConfig,
    OrientationEstimator,
    OrientationMap,
    estimate_orientation_torch,
    to_gray,
)
from hairbot.state.grid import GridConfig, HairState


@dataclass(kw_only=True)
class PerceptionConfig:
    """Everything the estimator needs besides the views."""

    orientation: OrientationConfig = field(default_factory=OrientationConfig)
    """The 2D orientation filter bank."""
    lift: LiftConfig = field(default_factory=LiftConfig)
    """Multi-view lifting."""
    grid: GridConfig = field(default_factory=GridConfig)
    """The state's voxel grid."""
    saturation_level: int = 250
    """A hair pixel with any channel at or above this (of 255) is saturated."""
    max_saturated: float = 0.3
    """A view with more than this fraction of saturated hair pixels is skipped."""
    min_sharpness: float = 0.35
    """A view whose fine-detail ratio on the hair is below this is skipped as blurred (module docstring)."""
    backend: Literal["opencv", "torch"] = "opencv"
    """Orientation filtering: OpenCV on the CPU, or torch conv2d on `device`."""
    device: str = "cpu"
    """Torch device of the torch backend ("cpu", "cuda:0")."""

    def validate(self) -> "PerceptionConfig":
        self.orientation.validate()
        self.lift.validate()
        if not (0 < self.saturation_level <= 255):
            raise ConfigError(f"PerceptionConfig.saturation_level: expected in (0, 255], got {self.saturation_level}")
        for name in ("max_saturated", "min_sharpness"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise ConfigError(f"PerceptionConfig.{name}: expected in [0, 1], got {value!r}")
        if self.backend not in ("opencv", "torch"):
            raise ConfigError(f"PerceptionConfig.backend: expected 'opencv' or 'torch', got {self.backend!r}")
        return self


@dataclass
class PerceptionResult:
    """The estimated state and how it was made."""

    state: HairState
    """The volumetric state (numpy) on `PerceptionConfig.grid`."""
    points: OrientedPoints
    """The lifted oriented points it was voxelized from."""
    views: list[str]
    """Names of the views used, in order."""
    orientations: list[OrientationMap]
    """The 2D orientation map of each used view."""
    skipped: dict[str, str] = field(default_factory=dict)
    """View name -> why it was left out (saturated, blurred)."""
    counts: dict = field(default_factory=dict)
    """Lifting counts (`LiftResult.counts`)."""
    timings_s: dict = field(default_factory=dict)
    """Wall time of each stage, s: {"checks", "orientation", "lifting", "voxelize", "total"}."""


def sharpness(view: View) -> float:
    """The fine-detail ratio mean|I - G_1 * I| / mean|I - G_3 * I| over the hair mask (module docstring)."""
    gray = to_gray(view.rgb)
    fine = np.abs(gray - cv2.GaussianBlur(gray, (0, 0), 1.0))[view.mask]
    coarse = np.abs(gray - cv2.GaussianBlur(gray, (0, 0), 3.0))[view.mask]
    return float(fine.mean() / max(float(coarse.mean()), 1e-9))


def view_quality(view: View, config: PerceptionConfig) -> str | None:
    """Why a valid view should not be used (saturated or blurred hair), or None when it is fine."""
    hair = view.rgb[view.mask]
    saturated = float((hair.max(axis=1) >= config.saturation_level).mean())
    if saturated > config.max_saturated:
        return f"saturated: {saturated:.0%} of the hair pixels (limit {config.max_saturated:.0%})"
    ratio = sharpness(view)
    if ratio < config.min_sharpness:
        return (
            f"blurred: fine-detail ratio {ratio:.2f} on the hair (sharp views: 0.45-0.6, limit {config.min_sharpness})"
        )
    return None


def estimate_state(views: Sequence[View], config: PerceptionConfig | None = None) -> PerceptionResult:
    """The hair state from multi-view RGB-D: raises `ViewError` on a bad view, `PerceptionError` when fewer than
    `lift.min_views` views pass the quality screen or no point survives the multi-view checks."""
    config = (config or PerceptionConfig()).validate()
    t0 = time.perf_counter()
    names = [v.name for v in views]
    if len(set(names)) != len(names):
        raise ConfigError(f"estimate_state: view names must be unique, received {names}")
    used, skipped = [], {}
    for view in views:
        view.validate()
        reason = view_quality(view, config)
        if reason is None:
            used.append(view)
        else:
            skipped[view.name] = reason
    if len(used) < config.lift.min_views:
        detail = "; ".join(f"{k}: {v}" for k, v in skipped.items())
        raise PerceptionError(
            f"{len(used)} of {len(views)} views are usable, at least {config.lift.min_views} needed"
            + (f" (skipped {detail})" if detail else "")
        )
    t1 = time.perf_counter()
    if config.backend == "torch":
        gray = np.stack([to_gray(v.rgb) for v in used])
        masks = np.stack([v.mask for v in used])
        angle, conf = estimate_orientation_torch(gray, masks, config.orientation, device=config.device)
        maps = [OrientationMap(angle=a, confidence=c) for a, c in zip(angle.cpu().numpy(), conf.cpu().numpy())]
    else:
        estimator = OrientationEstimator(config.orientation)
        maps = [estimator.estimate(v.rgb, v.mask) for v in used]
    t2 = time.perf_counter()
    lifted = lift(used, maps, config.lift)
    t3 = time.perf_counter()
    if len(lifted.points.xyz) == 0:
        raise PerceptionError(
            f"no hair point passed the multi-view checks ({lifted.counts}): the views do not overlap enough"
        )
    state = points_to_state(lifted.points, config.grid)
    t4 = time.perf_counter()
    return PerceptionResult(
        state=state,
        points=lifted.points,
        views=[v.name for v in used],
        orientations=maps,
        skipped=skipped,
        counts=lifted.counts,
        timings_s={
            "checks": t1 - t0,
            "orientation": t2 - t1,
            "lifting": t3 - t2,
            "voxelize": t4 - t3,
            "total": t4 - t0,
        },
    )
