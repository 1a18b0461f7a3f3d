"""Perception on simulated hair, where the strands are the ground truth: the hair of a style, the capture poses,
the rendered views and the errors of an estimated state.

Errors follow the paper's protocol (appendix "Formal Definitions of the Evaluation Metrics"): the estimated
and the true state (the strands voxelized, `hairbot.state.voxelize_strands`) both become 2K oriented points at
their occupied voxel centres (`grid_to_points`), compared by CD_point and Err_ori with the definitions and
percentiles of `hairbot.metrics.summary` (`point_errors`; CD_strand is left out: its tracing costs more than
the estimate). The lifted points themselves are also compared with the strands' dense points
(`points_*`): that is the reconstruction before voxelization.
The views see the hair's outer layer only, so the part of CD_point from the true points to the estimate
includes the hidden inner hair.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from hairbot.errors import ConfigError
from hairbot.perception.cameras import Intrinsics
from hairbot.perception.capture import CaptureConfig, CapturePlan, plan_capture, sphere_poses, spread_subset
from hairbot.perception.lifting import OrientedPoints
from hairbot.perception.pipeline import PerceptionConfig, PerceptionResult, estimate_state
from hairbot.perception.render import RenderConfig, RenderedView, render_view
from hairbot.state.grid import HairState

PoseSource = Literal["robot", "sphere"]


def simulated_hair(
    style: str,
    seed: int = 0,
    strands: int | None = None,
    vertices: int | None = None,
    settle_steps: int = 0,
    device: str = "cpu",
) -> np.ndarray:
    """Strands [S, N, 3] m (head frame) of a preset style at the cpu-small size (by default), optionally
    settled under gravity for `settle_steps` simulator steps (cpu-small physics, Warp `device`)."""
    from hairbot.hair.styles import make_hairstyle
    from hairbot.sim.config import PRESET_SIZES

    default_s, default_n = PRESET_SIZES["cpu-small"]
    hair = make_hairstyle(style, strands or default_s, vertices or default_n, seed=seed)
    positions = np.asarray(hair.positions, dtype=np.float64)
    if settle_steps > 0:
        from hairbot.sim.solver import HairSolver

        solver = HairSolver(positions, device=device)
        for _ in range(settle_steps):
            solver.step()
        solver.check_finite()
        positions = np.asarray(solver.positions("head"), dtype=np.float64)[0]
    return positions


def capture_poses(
    views: int, source: PoseSource = "robot", config: CaptureConfig | None = None
) -> tuple[np.ndarray, CapturePlan | None]:
    """`views` camera poses [V, 4, 4] (T_head_cam): "sphere" places them on the capture cap; "robot" plans
    them through the arm: a first plan over twice as many cap viewpoints finds the reachable ones (part of the
    cap is beyond the arm), `views` of them spread evenly are chosen (`spread_subset`), and the returned plan
    visits exactly those. Fewer come back when the arm reaches fewer."""
    base = config or CaptureConfig()
    if source == "sphere":
        return sphere_poses(_with_views(base, views)), None
    if source != "robot":
        raise ConfigError(f"capture_poses: expected source 'robot' or 'sphere', got {source!r}")
    survey = plan_capture(_with_views(base, min(512, 2 * views)))
    if len(survey.q) <= views:
        return survey.T_head_cam, survey
    pick = spread_subset(survey.directions, views)
    plan = plan_capture(base, directions=survey.directions[pick])
    return plan.T_head_cam, plan


def _with_views(config: CaptureConfig, views: int) -> CaptureConfig:
    from dataclasses import replace

    return replace(config, views=views)


class SimulatedCapture:
    """A wrist camera on simulated hair: the capture poses planned once, then `observe(strands)` renders the
    views of the current strands and estimates the state (the closed loop's `estimated` perception).

    views: how many views; poses: "robot" (through the arm, `capture_poses`) or "sphere"; intrinsics: the
    camera at its image size (None: the D405 at 320 x 180); render / perception: their configs."""

    def __init__(
        self,
        views: int = 16,
        poses: PoseSource = "robot",
        intrinsics: Intrinsics | None = None,
        render: RenderConfig | None = None,
        perception: PerceptionConfig | None = None,
    ):
        self.intrinsics = (intrinsics or Intrinsics.d405().scaled(320, 180)).validate()
        self.render = (render or RenderConfig()).validate()
        self.perception = (perception or PerceptionConfig()).validate()
        self.poses, self.plan = capture_poses(views, poses)

    def observe(self, strands_head: np.ndarray) -> PerceptionResult:
        """The estimated state of strands [S, N, 3] (m, head frame) seen from the capture poses."""
        views = [r.view for r in render_views(strands_head, self.poses, self.intrinsics, self.render)]
        return estimate_state(views, self.perception)


def render_views(
    strands_head: np.ndarray,
    poses: Sequence[np.ndarray],
    intrinsics: Intrinsics,
    config: RenderConfig | None = None,
) -> list[RenderedView]:
    """One rendered view per pose, named view_00, view_01, ... (seeds differ per view)."""
    from dataclasses import replace

    config = config or RenderConfig()
    return [
        render_view(strands_head, T, intrinsics, replace(config, seed=config.seed + i), name=f"view_{i:02d}")
        for i, T in enumerate(poses)
    ]


def state_errors(
    estimated: HairState, strands_head: np.ndarray, points: OrientedPoints | None = None, seed: int = 0
) -> dict[str, float]:
    """Errors of an estimated state against the strands (module docstring): cd_point_mean_m, cd_point_p90_m,
    err_ori_mean_deg, err_ori_p90_deg (state protocol), and, given the lifted points, points_cd_mean_m,
    points_cd_p90_m, points_err_ori_mean_deg and points_err_ori_p90_deg."""
    from hairbot.state.points import METRIC_POINTS, downsample_points, grid_to_points, strands_to_points
    from hairbot.state.voxelize import voxelize_strands

    truth = voxelize_strands(strands_head, estimated.grid, seed=seed)
    s = point_errors(*grid_to_points(estimated, METRIC_POINTS, seed), *grid_to_points(truth, METRIC_POINTS, seed))
    out = {
        "cd_point_mean_m": s["cd_mean"],
        "cd_point_p90_m": s["cd_p90"],
        "err_ori_mean_deg": s["ori_mean"],
        "err_ori_p90_deg": s["ori_p90"],
        "occupied_voxels": int(np.asarray(estimated.occupancy).sum()),
        "true_occupied_voxels": int(np.asarray(truth.occupancy).sum()),
    }
    if points is not None and len(points.xyz):
        dense = downsample_points(*strands_to_points(strands_head), 20 * METRIC_POINTS, seed)
        p = point_errors(*downsample_points(points.xyz, points.dirs, METRIC_POINTS, seed), *dense)
        out.update(
            points_cd_mean_m=p["cd_mean"],
            points_cd_p90_m=p["cd_p90"],
            points_err_ori_mean_deg=p["ori_mean"],
            points_err_ori_p90_deg=p["ori_p90"],
        )
    return out


def point_errors(
    pred_xyz: np.ndarray, pred_dir: np.ndarray, gt_xyz: np.ndarray, gt_dir: np.ndarray
) -> dict[str, float]:
    """CD_point and Err_ori with their 90th percentiles as `hairbot.metrics.summary` defines them (CD: the
    percentile of each direction's nearest distances, averaged; Err_ori: predictions within the metrics'
    `max_dist_m` of their nearest true point), without its strand tracing. -> {"cd_mean", "cd_p90" (m),
    "ori_mean", "ori_p90" (degrees)}."""
    import torch

    from hairbot.metrics import MetricsConfig, nearest

    p = torch.as_tensor(np.asarray(pred_xyz, np.float64))
    g = torch.as_tensor(np.asarray(gt_xyz, np.float64))
    centre = g.mean(0)
    d_pg, index = nearest((p - centre)[None], (g - centre)[None])
    d_gp, _ = nearest((g - centre)[None], (p - centre)[None])
    d_pg, d_gp, index = d_pg[0].numpy(), d_gp[0].numpy(), index[0].numpy()
    keep = d_pg <= MetricsConfig().max_dist_m
    a = np.asarray(pred_dir, np.float64)[keep]
    b = np.asarray(gt_dir, np.float64)[index[keep]]
    angles = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.abs(np.sum(a * b, axis=1))))
    return {
        "cd_mean": float(0.5 * (d_pg.mean() + d_gp.mean())),
        "cd_p90": float(0.5 * (np.percentile(d_pg, 90) + np.percentile(d_gp, 90))),
        "ori_mean": float(angles.mean()) if len(angles) else float("nan"),
        "ori_p90": float(np.percentile(angles, 90)) if len(angles) else float("nan"),
    }
