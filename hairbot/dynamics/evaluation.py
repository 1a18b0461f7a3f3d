"""The dynamics models' Table I: one-step prediction quality on held-out transitions of a dataset.

Paper, "Formal Definitions of the Evaluation Metrics" and Table I: for every transition (state, motion ->
next state) of the chosen split, a model predicts the next state from the state and the motion's key poses;
the prediction and the true next state become voxel-centre points with orientations, each down-sampled to
`points` (the paper's 2,000; `grid_to_points`), and `hairbot.metrics.summary` compares them over the
near-motion region (within 3 cm of the comb's swept path): CD_point, Err_ori (2 cm gate) and CD_strand, each as
its mean and 90th percentile. A model's figure is the mean over transitions, with a bootstrap confidence
interval (resampling transitions). The identity model (next = current) is the floor every learned model must
beat. Lengths in m, angles in degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from hairbot.dynamics.protocol import DynamicsModel
from hairbot.errors import ConfigError, require

METRICS = ("cd_point", "err_ori", "cd_strand")
"""The metrics of Table I, in its column order."""
FIGURES = tuple(f"{m}_{s}" for m in METRICS for s in ("mean", "p90"))
"""The six figures of a row: each metric's mean and 90th percentile (near-motion region)."""


@dataclass(kw_only=True, frozen=True)
class EvalConfig:
    """Which transitions, how they are compared, and the confidence intervals."""

    split: str = "unseen"
    """Dataset split: "unseen" (held-out hairstyles), "train" or "all"."""
    limit: int | None = None
    """At most this many transitions, spread evenly over the split (None: all)."""
    points: int = 2000
    """Points each state is down-sampled to (the paper's 2,000)."""
    batch: int = 8
    """Transitions per prediction batch."""
    bootstrap: int = 1000
    """Bootstrap resamples for the confidence intervals (0: none)."""
    confidence: float = 0.95
    """Two-sided coverage of the intervals."""
    seed: int = 0
    """Seed of the down-sampling and the bootstrap."""

    def validate(self) -> "EvalConfig":
        need = lambda ok, name, expected: require(self, ok, name, expected)  # noqa: E731
        need(self.split in ("unseen", "train", "all"), "split", "unseen, train or all")
        need(self.limit is None or (isinstance(self.limit, int) and self.limit >= 1), "limit", "None or an int >= 1")
        need(isinstance(self.points, int) and self.points >= 10, "points", "an int >= 10")
        need(isinstance(self.batch, int) and self.batch >= 1, "batch", "an int >= 1")
        need(isinstance(self.bootstrap, int) and self.bootstrap >= 0, "bootstrap", "an int >= 0")
        need(0.5 <= self.confidence < 1.0, "confidence", "in [0.5, 1)")
        return self


def bootstrap_interval(values: np.ndarray, resamples: int, confidence: float, seed: int) -> tuple[float, float]:
    """(low, high) percentile bootstrap interval of the mean of values [T] (NaN-free); (NaN, NaN) if empty or
    resamples is 0."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0 or resamples == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(resamples, len(v)))].mean(axis=1)
    tail = 50.0 * (1.0 - confidence)
    return float(np.percentile(means, tail)), float(np.percentile(means, 100.0 - tail))


def transition_figures(pred, truth, tips: np.ndarray, axes: np.ndarray, duration_s: float, points: int, seed: int):
    """The six figures (`FIGURES`) of one prediction against the true next state, near the motion; all NaN and
    "empty": True when either state has no occupied voxel."""
    from hairbot.metrics import summary
    from hairbot.state.points import grid_to_points
    from hairbot.stroke import Stroke

    pxyz, pdir = grid_to_points(pred, points, seed)
    gxyz, gdir = grid_to_points(truth, points, seed)
    if len(pxyz) == 0 or len(gxyz) == 0:  # an empty prediction (or truth): no figure; `_row` counts them
        return {f"{m}_{s}": float("nan") for m in METRICS for s in ("mean", "p90")} | {"empty": True}
    stroke = Stroke(tips=np.asarray(tips, np.float64), axes=np.asarray(axes, np.float64), duration_s=duration_s)
    near = summary(pxyz, pdir, gxyz, gdir, stroke)["near"]
    return {f"{m}_{s}": float(near[m]["mean" if s == "mean" else "p90"]) for m in METRICS for s in ("mean", "p90")}


def evaluate(
    models: Mapping[str, DynamicsModel],
    data_root,
    config: EvalConfig | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Table I over `models` (name -> model on the dataset's grid) -> {"rows": [{"model", "transitions",
    "<figure>": mean, "<figure>_ci": [low, high], "predict_s", "empty_predictions"}], "split", "transitions",
    "points", "wall_s"} (an empty predicted state has no figures: it is left out of the means and counted);
    `progress(done, total)` after every batch."""
    from hairbot.data.dataset import TransitionDataset
    from hairbot.state.grid import HairState

    cfg = (config or EvalConfig()).validate()
    start = time.perf_counter()
    data = TransitionDataset(data_root, split=cfg.split, motion_map=False)
    if len(data) == 0:
        raise ConfigError(f"eval dynamics: {data_root} holds no kept transition in the {cfg.split!r} split")
    grid = data.shards.grid
    for name, model in models.items():
        if model.grid != grid:
            raise ConfigError(
                f"eval dynamics: model {name!r} expects the grid {model.grid.shape} @ {model.grid.voxel_m} m, the "
                f"dataset has {grid.shape} @ {grid.voxel_m} m"
            )
    count = len(data) if cfg.limit is None else min(cfg.limit, len(data))
    chosen = np.unique(np.linspace(0, len(data) - 1, count).round().astype(int))
    per_model: dict[str, list[dict]] = {name: [] for name in models}
    predict_s = dict.fromkeys(models, 0.0)
    for b in range(0, len(chosen), cfg.batch):
        items = [data[int(i)] for i in chosen[b : b + cfg.batch]]
        states = HairState.stack(
            [
                HairState(occupancy=it["occupancy"].numpy(), orientation=it["orientation"].numpy(), grid=grid)
                for it in items
            ]
        )
        tips = np.stack([it["key_tips"].numpy() for it in items])
        axes = np.stack([it["key_axes"].numpy() for it in items])
        for name, model in models.items():
            t0 = time.perf_counter()
            with torch.no_grad():
                predicted = model.predict(states, (tips, axes)).to_numpy()
            predict_s[name] += time.perf_counter() - t0
            for j, it in enumerate(items):
                truth = HairState(
                    occupancy=it["next_occupancy"].numpy(), orientation=it["next_orientation"].numpy(), grid=grid
                )
                per_model[name].append(
                    transition_figures(
                        predicted[j], truth, tips[j], axes[j], float(it["duration_s"]), cfg.points, cfg.seed
                    )
                )
        if progress is not None:
            progress(min(b + cfg.batch, len(chosen)), len(chosen))
    rows = [_row(name, per_model[name], predict_s[name], cfg) for name in models]
    return {
        "split": cfg.split,
        "transitions": len(chosen),
        "points": cfg.points,
        "confidence": cfg.confidence,
        "rows": rows,
        "wall_s": time.perf_counter() - start,
    }


def _row(name: str, figures: Sequence[dict], predict_s: float, cfg: EvalConfig) -> dict:
    row: dict = {"model": name, "transitions": len(figures), "predict_s": predict_s}
    row["empty_predictions"] = sum(1 for f in figures if f.get("empty"))
    for k, key in enumerate(FIGURES):
        values = np.array([f[key] for f in figures], dtype=np.float64)
        values = values[np.isfinite(values)]  # a transition whose near region holds no point has none
        row[key] = float(values.mean()) if len(values) else float("nan")
        low, high = bootstrap_interval(values, cfg.bootstrap, cfg.confidence, cfg.seed + k)
        row[f"{key}_ci"] = [low, high]
        row[f"{key}_count"] = int(len(values))
    return row


def format_table(report: dict) -> str:
    """Table I as text: one row per model, CD in mm and Err_ori in degrees, with the interval half-widths."""
    header = f"{'model':24s}" + "".join(f"{f:>18s}" for f in FIGURES)
    lines = [header]
    for row in report["rows"]:
        cells = []
        for f in FIGURES:
            scale = 1.0 if f.startswith("err_ori") else 1000.0
            low, high = row[f"{f}_ci"]
            half = 0.5 * (high - low) * scale if math.isfinite(low) else float("nan")
            cells.append(f"{row[f] * scale:10.3f} +-{half:5.3f}")
        empty = row.get("empty_predictions", 0)
        name = row["model"] + (f" ({empty} empty)" if empty else "")
        lines.append(f"{name:24s}" + "".join(f"{c:>18s}" for c in cells))
    return "\n".join(lines)
