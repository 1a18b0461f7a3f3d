"""Brute-force pure-numpy references of the metrics and the motion map, written straight from the paper's
formulas with explicit loops where that is clearer. Tests only: slow, small inputs."""

from __future__ import annotations

import numpy as np


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point p to the line segment [a, b] (a point when a == b)."""
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def cd_point(pred: np.ndarray, gt: np.ndarray) -> float:
    d = np.linalg.norm(pred[:, None, :] - gt[None, :, :], axis=-1)  # [P, Q]
    return 0.5 * (d.min(axis=0).mean() + d.min(axis=1).mean())


def nearest_distances(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(each pred point's nearest gt distance, each gt point's nearest pred distance)."""
    d = np.linalg.norm(pred[:, None, :] - gt[None, :, :], axis=-1)
    return d.min(axis=1), d.min(axis=0)


def orientation_errors(pred_xyz, pred_dir, gt_xyz, gt_dir, max_dist: float = 0.02) -> np.ndarray:
    errors = []
    for p, v in zip(pred_xyz, pred_dir):
        d = np.linalg.norm(gt_xyz - p, axis=-1)
        j = int(np.argmin(d))
        if d[j] > max_dist:
            continue
        cos = abs(float(v @ gt_dir[j])) / (np.linalg.norm(v) * np.linalg.norm(gt_dir[j]))
        errors.append(np.degrees(np.arccos(min(1.0, cos))))
    return np.asarray(errors)


def err_ori(pred_xyz, pred_dir, gt_xyz, gt_dir, max_dist: float = 0.02) -> float:
    e = orientation_errors(pred_xyz, pred_dir, gt_xyz, gt_dir, max_dist)
    return float(e.mean()) if len(e) else float("nan")


def directed_strand_distance(a: np.ndarray, b: np.ndarray) -> float:
    """D(A, B): mean over the vertices of A of the distance to the nearest segment of polyline B."""
    segments = [(b[0], b[0])] if len(b) == 1 else list(zip(b[:-1], b[1:]))
    return float(np.mean([min(point_segment_distance(p, s, e) for s, e in segments) for p in a]))


def strand_min_distances(source: list[np.ndarray], target: list[np.ndarray]) -> np.ndarray:
    return np.array([min(directed_strand_distance(s, t) for t in target) for s in source])


def cd_strand(pred: list[np.ndarray], gt: list[np.ndarray]) -> float:
    return 0.5 * (strand_min_distances(pred, gt).mean() + strand_min_distances(gt, pred).mean())


def motion_map(
    centers: np.ndarray, tips: np.ndarray, axes: np.ndarray, length_m: float, voxel_m: float, radius_voxels: float
) -> np.ndarray:
    """Dense reference: centers [X, Y, Z, 3] m; tips, axes [K, 3] -> [X, Y, Z, K, 2]."""
    out = np.zeros(centers.shape[:3] + (len(tips), 2))
    for k, (tip, axis) in enumerate(zip(tips, axes)):
        axis = axis / np.linalg.norm(axis)
        rel = centers - tip
        along = rel @ axis  # m from the tip
        perp = np.linalg.norm(rel - along[..., None] * axis, axis=-1) / voxel_m
        valid = (along >= 0) & (along <= length_m) & (perp <= radius_voxels)
        out[..., k, 0] = np.where(valid, perp / radius_voxels, 0.0)
        out[..., k, 1] = valid
    return out
