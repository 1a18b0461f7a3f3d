"""Evaluation metrics of hair states: CD_point, Err_ori, CD_strand, their percentiles, and the relative error.

Definitions follow the paper, appendix "Formal Definitions of the Evaluation Metrics", exactly:

- CD_point(P, Q) = 1/2 (mean_{q in Q} min_{p in P} |q - p| + mean_{p in P} min_{q in Q} |p - q|), not squared.
- Err_ori: every predicted point is matched to its nearest ground-truth point; matches farther than `max_dist`
  (2 cm) are discarded; the error is the angle between the two lines, arccos(|cos|) in degrees (computed as
  atan2(|a x b|, |a . b|), the same angle without arccos's loss of precision near 0), averaged over the kept
  predictions.
- CD_strand(P, G) = 1/2 (mean_{P} min_{G} D(P, G) + mean_{G} min_{P} D(G, P)) over strand segments, with
  D(A, B) = mean over the vertices a_k of A of the distance from a_k to the nearest line segment
  [b_l, b_{l+1}] of B (point-to-segment). A one-vertex polyline counts as a point (a zero-length segment).
- Percentiles (`summary`): for CD_point, each point's nearest distance in both directions, the percentiles of
  each direction, averaged over the two; the same for CD_strand with each segment's min_D; Err_ori has one
  distribution (the kept predictions). "mean" is the metric itself.
- Near-motion region (`summary` with a stroke): points within `near_radius_m` (default 3 cm) of the region the
  tool's centre line sweeps (`hairbot.state.motion.distance_to_tool_path`), segments whose mean vertex is;
  prediction and ground truth are both cropped to it and compared there.
- relative error (paper, closed-loop results): CD_strand(current, goal) / CD_strand(initial, goal).

Every metric takes numpy arrays or torch tensors; the computation is batched torch on the inputs' device (numpy
runs in float64 on the CPU), chunked so that no block exceeds `chunk_bytes`. The planner's entry points are
`cd_point_batched` and `cd_strand_batched` (B predicted states against one goal, -> [B]).
CD_strand prunes exactly: a source segment is measured against the few target segments nearest by a
bounding-sphere lower bound, and against all of them only where that bound cannot prove the minimum is among
them (`segment_distances`). Those point-to-segment distances run in a Warp kernel
(`hairbot.state.segment_distance_kernels`) on the CPU and on the CUDA devices Warp runs on, in batched torch
ops elsewhere (`Backend`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch

from hairbot.errors import ConfigError, HairbotError
from hairbot.state.motion import distance_to_tool_path
from hairbot.state.segments import SegmentConfig, Segments, trace_point_segments
from hairbot.stroke import Stroke

Array = np.ndarray | torch.Tensor
Polylines = Segments | Sequence[Array]

CHUNK_BYTES = 1 << 28
"""Default largest intermediate block of the batched metrics (256 MiB)."""
CANDIDATES = 32
"""Target segments CD_strand measures per source segment before the bound check (see `segment_distances`)."""
_BOUND_SLACK_M = 1e-6
"""Subtracted from the pruning lower bound, so float rounding cannot make it exceed a true distance."""
_FAR_M2 = 1.0e6
"""Squared distance given to padding edges (1 km away), so they never win a minimum."""
Backend = Literal["auto", "warp", "torch"]
"""What evaluates CD_strand's point-to-segment distances: "warp" the kernel of
`hairbot.state.segment_distance_kernels` (the CPU and CUDA devices Warp runs on), "torch" batched torch ops
(any device; the reference), "auto" Warp on the CPU, torch elsewhere (the CUDA kernel has not been through
its GPU test yet, and torch on an H100 takes 17 ms for 48 states)."""
_BACKENDS = ("auto", "warp", "torch")


class MetricError(HairbotError, ValueError):
    """A metric got inputs it is undefined on (empty sets, mismatched shapes)."""


@dataclass(kw_only=True, frozen=True)
class MetricsConfig:
    """Options of `summary`."""

    max_dist_m: float = 0.02
    """Err_ori: predictions farther than this from every ground-truth point are discarded, m (paper: 2 cm)."""
    near_radius_m: float = 0.03
    """Near-motion region: points within this distance of the tool centre line's swept region, m."""
    near_poses: int = 64
    """Poses (uniform in time) the stroke is sampled at to build its swept region."""
    percentiles: tuple[float, ...] = (50.0, 75.0, 90.0, 95.0)
    """Percentiles reported, in [0, 100]."""
    segments: SegmentConfig = field(default_factory=SegmentConfig)
    """How CD_strand reconstructs strand segments from the oriented points."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        if not (math.isfinite(self.max_dist_m) and self.max_dist_m > 0):
            raise ConfigError(f"MetricsConfig.max_dist_m: expected a finite value > 0 m, received {self.max_dist_m}")
        if not (math.isfinite(self.near_radius_m) and self.near_radius_m > 0):
            raise ConfigError(
                f"MetricsConfig.near_radius_m: expected a finite value > 0 m, received {self.near_radius_m}"
            )
        if self.near_poses < 2:
            raise ConfigError(f"MetricsConfig.near_poses: expected >= 2, received {self.near_poses}")
        if not self.percentiles or not all(0.0 <= p <= 100.0 for p in self.percentiles):
            raise ConfigError(f"MetricsConfig.percentiles: expected values in [0, 100], received {self.percentiles}")


# ---------------------------------------------------------------------------------------------------------
# Inputs.
def _points(x: Array, name: str, device: torch.device | str | None = None) -> torch.Tensor:
    """[..., P, 3] numpy (-> float64 CPU) or torch (float32/64 kept) -> tensor."""
    t = torch.as_tensor(x) if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x, dtype=np.float64))
    if not t.is_floating_point():
        t = t.to(torch.float64)
    if device is not None:
        t = t.to(device)
    if t.dim() < 2 or t.shape[-1] != 3:
        raise MetricError(f"{name}: expected [..., P, 3] points, received shape {tuple(t.shape)}")
    if t.shape[-2] == 0:
        raise MetricError(f"{name}: expected at least one point, received none")
    return t


def _segments(x: Polylines, name: str, device: torch.device | str | None = None) -> Segments:
    if isinstance(x, Segments):
        seg = x if device is None else Segments(vertices=x.vertices.to(device), valid=x.valid.to(device))
    else:
        if len(x) == 0:
            raise MetricError(f"{name}: expected at least one polyline, received none")
        first = x[0]
        dtype = first.dtype if isinstance(first, torch.Tensor) and first.is_floating_point() else torch.float64
        seg = Segments.from_polylines(x, device=device if device is not None else "cpu", dtype=dtype)
    if seg.vertices.shape[-2] < 2:  # room for one edge per segment
        pad = torch.zeros_like(seg.vertices[..., :1, :])
        seg = Segments(
            vertices=torch.cat([seg.vertices, pad], -2),
            valid=torch.cat([seg.valid, torch.zeros_like(seg.valid[..., :1])], -1),
        )
    return seg


def _common_dtype(*tensors: torch.Tensor) -> torch.dtype:
    return torch.float64 if any(t.dtype == torch.float64 for t in tensors) else torch.float32


# ---------------------------------------------------------------------------------------------------------
# Nearest neighbours.
def nearest(
    query: torch.Tensor, ref: torch.Tensor, chunk_bytes: int = CHUNK_BYTES
) -> tuple[torch.Tensor, torch.Tensor]:
    """For every query point the distance to, and index of, the nearest reference point (exact differences,
    no |a|^2 - 2ab + |b|^2 shortcut). query [B, N, 3], ref [B or 1, M, 3] -> ([B, N], [B, N] int64)."""
    batch = max(query.shape[0], ref.shape[0])
    ref = ref.expand(batch, -1, -1)
    query = query.expand(batch, -1, -1)
    rows = max(1, chunk_bytes // (query.element_size() * batch * ref.shape[1] * 2))
    dist, index = [], []
    for lo in range(0, query.shape[1], rows):
        d = torch.cdist(query[:, lo : lo + rows], ref, compute_mode="donot_use_mm_for_euclid_dist")
        best = d.min(dim=-1)
        dist.append(best.values)
        index.append(best.indices)
    return torch.cat(dist, 1), torch.cat(index, 1)


def _point_distances(pred: torch.Tensor, gt: torch.Tensor, chunk_bytes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(pred -> gt nearest distance [B, P], gt -> pred nearest distance [B, Q])."""
    dtype = _common_dtype(pred, gt)
    pred, gt = pred.to(dtype), gt.to(dtype)
    centre = gt.mean(dim=(0, 1))  # smaller coordinates, smaller rounding
    pred, gt = pred - centre, gt - centre
    return nearest(pred, gt, chunk_bytes)[0], nearest(gt, pred, chunk_bytes)[0]


def cd_point_batched(pred_xyz: Array, gt_xyz: Array, chunk_bytes: int = CHUNK_BYTES) -> torch.Tensor:
    """CD_point of a batch of predictions against one or a batch of ground truths.
    pred [B, P, 3], gt [Q, 3] or [B, Q, 3] -> [B] m, on the device of pred."""
    pred = _points(pred_xyz, "cd_point_batched pred")
    gt = _points(gt_xyz, "cd_point_batched gt", pred.device)
    if pred.dim() != 3:
        raise MetricError(f"cd_point_batched: expected pred [B, P, 3], received {tuple(pred.shape)}")
    gt = gt[None] if gt.dim() == 2 else gt
    d_pg, d_gp = _point_distances(pred, gt, chunk_bytes)
    return 0.5 * (d_gp.mean(-1) + d_pg.mean(-1))


def cd_point(pred_xyz: Array, gt_xyz: Array) -> float:
    """Symmetric point Chamfer distance, m. pred [P, 3], gt [Q, 3]."""
    pred = _points(pred_xyz, "cd_point pred")
    gt = _points(gt_xyz, "cd_point gt", pred.device)
    if pred.dim() != 2 or gt.dim() != 2:
        raise MetricError(f"cd_point: expected [P, 3] and [Q, 3], received {tuple(pred.shape)} and {tuple(gt.shape)}")
    return float(cd_point_batched(pred[None], gt[None])[0])


def _line_angles_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle between lines a and b [..., 3] (any lengths > 0), degrees in [0, 90]."""
    cross = torch.linalg.cross(a, b, dim=-1).norm(dim=-1)
    dot = (a * b).sum(-1).abs()
    return torch.rad2deg(torch.atan2(cross, dot))


def _orientation_errors(
    pred_xyz: Array, pred_dir: Array, gt_xyz: Array, gt_dir: Array, max_dist: float
) -> torch.Tensor:
    """Per kept prediction, the line angle to its nearest ground-truth point, degrees [n_kept]."""
    pred = _points(pred_xyz, "err_ori pred_xyz")
    pdir = _points(pred_dir, "err_ori pred_dir", pred.device)
    gt = _points(gt_xyz, "err_ori gt_xyz", pred.device)
    gdir = _points(gt_dir, "err_ori gt_dir", pred.device)
    if pred.dim() != 2 or pdir.shape != pred.shape or gt.dim() != 2 or gdir.shape != gt.shape:
        raise MetricError(
            f"err_ori: expected pred_xyz, pred_dir [P, 3] and gt_xyz, gt_dir [Q, 3], received "
            f"{tuple(pred.shape)}, {tuple(pdir.shape)}, {tuple(gt.shape)}, {tuple(gdir.shape)}"
        )
    dtype = _common_dtype(pred, gt)
    centre = gt.to(dtype).mean(0)
    dist, index = nearest((pred.to(dtype) - centre)[None], (gt.to(dtype) - centre)[None])
    keep = dist[0] <= max_dist
    return _line_angles_deg(pdir.to(dtype)[keep], gdir.to(dtype)[index[0][keep]])


def err_ori(pred_xyz: Array, pred_dir: Array, gt_xyz: Array, gt_dir: Array, max_dist: float = 0.02) -> float:
    """Mean orientation error, degrees, of the predictions within `max_dist` m of the ground truth (NaN when
    none is). pred_xyz, pred_dir [P, 3]; gt_xyz, gt_dir [Q, 3]; directions any length > 0, sign free."""
    angles = _orientation_errors(pred_xyz, pred_dir, gt_xyz, gt_dir, max_dist)
    return float(angles.mean()) if angles.numel() else float("nan")


# ---------------------------------------------------------------------------------------------------------
# Strand segments.
@dataclass(frozen=True)
class _Edges:
    """The line segments of a padded segment set, ready for point-to-segment distances."""

    start: torch.Tensor  # [B, M, E, 3] m
    vector: torch.Tensor  # [B, M, E, 3] m, start -> end
    length2: torch.Tensor  # [B, M, E] m^2
    far: torch.Tensor  # [B, M, E] m^2: 0 for real edges, _FAR_M2 for padding
    centre: torch.Tensor  # [B, M, 3] m, mean vertex (bounding sphere centre)
    radius: torch.Tensor  # [B, M] m, farthest vertex from the centre
    ok: torch.Tensor  # [B, M] bool, the segment has a vertex


def _edges(seg: Segments, dtype: torch.dtype) -> _Edges:
    v, valid = seg.vertices.to(dtype), seg.valid
    single = valid.sum(-1) == 1  # a one-vertex segment is the zero-length edge at its vertex
    start = v[..., :-1, :]
    nxt = valid[..., 1:]
    end = torch.where(nxt[..., None], v[..., 1:, :], start)
    real = valid[..., :-1] & (nxt | single[..., None])
    vector = end - start
    centre = seg.anchors().to(dtype)
    spread = torch.where(valid, (v - centre[..., None, :]).norm(dim=-1), torch.zeros_like(v[..., 0]))
    return _Edges(
        start=start,
        vector=vector,
        length2=(vector * vector).sum(-1),
        far=torch.where(real, 0.0, _FAR_M2).to(dtype),
        centre=centre,
        radius=spread.amax(-1),
        ok=valid.any(-1),
    )


def _mean_edge_distance(
    x: torch.Tensor,
    x_valid: torch.Tensor,
    start: torch.Tensor,
    vector: torch.Tensor,
    length2: torch.Tensor,
    far: torch.Tensor,
) -> torch.Tensor:
    """D(A, G) for source vertices x [..., L, 3] (valid [..., L]) against K targets' edges start, vector
    [..., K, E, 3] (length2, far [..., K, E]); leading dims broadcast -> [..., K] m (NaN: no source vertex)."""
    # Components kept apart: reductions over a trailing dim of 3 are slow, fused multiply-adds are not.
    xs = x[..., None, :, None, :].unbind(-1)  # 3 x [..., 1, L, 1]
    a = start[..., :, None, :, :].unbind(-1)  # 3 x [..., K, 1, E]
    u = vector[..., :, None, :, :].unbind(-1)
    uu = length2[..., :, None, :]
    dx, dy, dz = xs[0] - a[0], xs[1] - a[1], xs[2] - a[2]  # x - a  [..., K, L, E]
    w = (dx * u[0]).addcmul_(dy, u[1]).addcmul_(dz, u[2])  # (x - a).u
    t = torch.where(uu > 0, w / uu.clamp_min(1e-30), torch.zeros_like(w)).clamp_(0.0, 1.0)
    # The residual x - a - t u itself, not |x - a|^2 - (...): no cancellation for points on the line.
    dx.addcmul_(t, u[0], value=-1.0)
    dy.addcmul_(t, u[1], value=-1.0)
    dz.addcmul_(t, u[2], value=-1.0)
    d2 = dx.square_().addcmul_(dy, dy).addcmul_(dz, dz).add_(far[..., :, None, :])  # |x - a - t u|^2
    dist = d2.amin(-1).clamp_min_(0.0).sqrt_()  # [..., K, L]
    weight = x_valid[..., None, :].to(dist.dtype)
    return (dist * weight).sum(-1) / weight.sum(-1)


def _use_kernels(backend: Backend, device: torch.device) -> bool:
    """Whether `segment_distances` evaluates D with the Warp kernel on `device` (see `Backend`)."""
    if backend not in _BACKENDS:
        raise MetricError(f"segment_distances backend: expected one of {_BACKENDS}, received {backend!r}")
    if backend == "torch":
        return False
    from hairbot.state.segment_distance_kernels import runs_on

    if backend == "warp" and not runs_on(device):
        raise MetricError(f"segment_distances backend 'warp': Warp does not run on {device}; use 'auto' or 'torch'")
    return (backend == "warp" or device.type == "cpu") and runs_on(device)


def segment_distances(
    source: Segments,
    target: Segments,
    chunk_bytes: int = CHUNK_BYTES,
    candidates: int = CANDIDATES,
    backend: Backend = "auto",
) -> torch.Tensor:
    """min over target segments G of D(A, G), for every source segment A (exact).

    source [Bs, Ms, Ls, 3], target [Bt, Mt, Lt, 3] with Bs, Bt equal or 1 -> [B, Ms] m (NaN for a source
    segment with no vertex, inf when the target has none). For each source segment only the `candidates`
    targets with the smallest lower bound max(0, |c_A - c_G| - r_A - r_G) (bounding spheres) are measured;
    where the best of them exceeds the smallest bound left out, the row is measured against every target.
    `backend` picks what evaluates D (`Backend`); `chunk_bytes` bounds the torch path's blocks.
    """
    dtype = _common_dtype(source.vertices, target.vertices)
    x, x_valid = source.vertices.to(dtype), source.valid
    edges = _edges(target, dtype)
    batch = max(x.shape[0], edges.start.shape[0])
    ms, ls = x.shape[1], x.shape[2]
    mt, ne = edges.start.shape[1], edges.start.shape[2]
    spheres = _edges(source, dtype)
    gap = torch.cdist(
        spheres.centre.expand(batch, -1, -1),
        edges.centre.expand(batch, -1, -1),
        compute_mode="donot_use_mm_for_euclid_dist",
    )  # no TF32 / |a|^2 - 2ab + |b|^2 rounding
    reach = spheres.radius.expand(batch, -1)[..., None] + edges.radius.expand(batch, -1)[:, None, :]
    bound = gap - reach - _BOUND_SLACK_M
    bound = torch.where(edges.ok.expand(batch, -1)[:, None, :], bound.clamp_min(0.0), math.inf)  # [B, Ms, Mt]
    k = min(candidates, mt)
    nearest_bounds, cand = torch.topk(bound, min(k + 1, mt), dim=-1, largest=False)
    left_out = nearest_bounds[..., k] if k < mt else torch.full_like(nearest_bounds[..., 0], math.inf)
    cand, cand_bound = cand[..., :k], nearest_bounds[..., :k]  # [B, Ms, k]
    fields = [t.expand(batch, *t.shape[1:]) for t in (edges.start, edges.vector, edges.length2, edges.far)]
    xb, vb = x.expand(batch, -1, -1, -1), x_valid.expand(batch, -1, -1)
    kernels = _use_kernels(backend, x.device)
    if kernels:
        from hairbot.state.segment_distance_kernels import min_distances

        target = (edges.start, edges.vector, edges.length2, edges.far)  # unexpanded: the kernel broadcasts
        rows = torch.arange(batch * ms, device=x.device)
        upper = torch.full((batch * ms,), math.inf, dtype=x.dtype, device=x.device)
        flat = (cand.reshape(-1, k), cand_bound.reshape(-1, k), upper)
        best = min_distances(x, x_valid, *target, rows // ms, rows % ms, *flat).view(batch, ms)
    else:
        b_index = torch.arange(batch, device=x.device)[:, None, None]
        rows = max(1, chunk_bytes // (batch * k * ls * ne * x.element_size() * 12))
        best = []
        for lo in range(0, ms, rows):
            c = cand[:, lo : lo + rows]
            d = _mean_edge_distance(xb[:, lo : lo + rows], vb[:, lo : lo + rows], *(f[b_index, c] for f in fields))
            d = torch.where(torch.isinf(cand_bound[:, lo : lo + rows]), math.inf, d)  # candidates with no vertex
            best.append(d.amin(-1))
        best = torch.cat(best, 1)  # [B, Ms]
    redo = (best > left_out) & vb.any(-1)
    if bool(redo.any()):
        bi, mi = redo.nonzero(as_tuple=True)
        if kernels:  # seeded with the candidates' best: only the targets that could beat it are measured
            every = torch.arange(mt, device=x.device).expand(len(bi), -1)
            best[bi, mi] = min_distances(x, x_valid, *target, bi, mi, every, bound[bi, mi], best[bi, mi])
        else:
            rows = max(1, chunk_bytes // (mt * ls * ne * x.element_size() * 12))
            for lo in range(0, len(bi), rows):
                b, m = bi[lo : lo + rows], mi[lo : lo + rows]
                d = _mean_edge_distance(xb[b, m], vb[b, m], *(f[b] for f in fields))  # [F, Mt]
                best[b, m] = torch.where(edges.ok.expand(batch, -1)[b], d, math.inf).amin(-1)
    return best


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over the last dim of the entries where mask [..., M] holds (NaN where none does)."""
    m = mask.to(values.dtype)
    return (torch.where(mask, values, torch.zeros_like(values)) * m).sum(-1) / m.sum(-1)


def cd_strand_batched(
    pred: Segments,
    gt: Segments,
    chunk_bytes: int = CHUNK_BYTES,
    candidates: int = CANDIDATES,
    backend: Backend = "auto",
) -> torch.Tensor:
    """CD_strand of a batch of predicted segment sets against one (or a batch of) ground truth: the planner's
    cost. pred [B, M, L, 3], gt [M', L', 3] or [B, M', L', 3] -> [B] m, on the device of pred.
    `candidates`, `backend`: see `segment_distances` (the answer does not depend on them beyond float
    rounding, only the time)."""
    pred = _segments(pred, "cd_strand_batched pred")
    gt = _segments(gt, "cd_strand_batched gt", pred.vertices.device)
    if pred.vertices.dim() != 4:
        raise MetricError(f"cd_strand_batched: expected pred [B, M, L, 3], received {tuple(pred.vertices.shape)}")
    if gt.vertices.dim() == 3:
        gt = Segments(vertices=gt.vertices[None], valid=gt.valid[None])
    d_pg = segment_distances(pred, gt, chunk_bytes, candidates, backend)  # [B, M]
    d_gp = segment_distances(gt, pred, chunk_bytes, candidates, backend)  # [B, M']
    return 0.5 * (_masked_mean(d_pg, pred.valid.any(-1)) + _masked_mean(d_gp, gt.valid.any(-1).expand_as(d_gp)))


def cd_strand(pred_segments: Polylines, gt_segments: Polylines) -> float:
    """Strand-level Chamfer distance, m, of two sets of polylines (lists of [n_i, 3] arrays, or unbatched
    `Segments`)."""
    pred = _segments(pred_segments, "cd_strand pred")
    gt = _segments(gt_segments, "cd_strand gt", pred.vertices.device)
    if pred.batch_shape or gt.batch_shape:
        raise MetricError("cd_strand: expected unbatched segment sets (use cd_strand_batched for batches)")
    for name, s in (("pred", pred), ("gt", gt)):
        if not bool(s.valid.any()):
            raise MetricError(f"cd_strand: {name} has no segment with a vertex")
    return float(cd_strand_batched(Segments(vertices=pred.vertices[None], valid=pred.valid[None]), gt)[0])


def relative_error(current: Polylines, goal: Polylines, initial: Polylines) -> float:
    """CD_strand(current, goal) / CD_strand(initial, goal): 1 at the start of a run, 0 at the goal."""
    start = cd_strand(initial, goal)
    if not start > 0:
        raise MetricError(f"relative_error: the initial state already matches the goal (CD_strand = {start})")
    return cd_strand(current, goal) / start


# ---------------------------------------------------------------------------------------------------------
# Summary.
def _stats(directions: Sequence[np.ndarray], mean: float, percentiles: Sequence[float]) -> dict[str, float]:
    """{"mean": mean, "p50": ..., ...}: each percentile averaged over the per-direction distributions."""
    out = {"mean": float(mean)}
    for p in percentiles:
        values = [float(np.percentile(d, p)) if len(d) else float("nan") for d in directions]
        out[f"p{p:g}"] = float(np.mean(values))
    return out


def _region_metrics(
    pred_xyz: np.ndarray,
    pred_dir: np.ndarray,
    gt_xyz: np.ndarray,
    gt_dir: np.ndarray,
    pred_seg: Segments,
    gt_seg: Segments,
    config: MetricsConfig,
) -> dict[str, dict[str, float]]:
    nan = {"mean": float("nan"), **{f"p{p:g}": float("nan") for p in config.percentiles}}
    out: dict[str, dict[str, float]] = {
        "counts": {
            "pred_points": len(pred_xyz),
            "gt_points": len(gt_xyz),
            "pred_segments": int(pred_seg.valid.any(-1).sum()),
            "gt_segments": int(gt_seg.valid.any(-1).sum()),
        }
    }
    if len(pred_xyz) and len(gt_xyz):
        d_pg, d_gp = _point_distances(torch.as_tensor(pred_xyz)[None], torch.as_tensor(gt_xyz)[None], CHUNK_BYTES)
        d_pg, d_gp = d_pg[0].numpy(), d_gp[0].numpy()
        out["cd_point"] = _stats([d_pg, d_gp], 0.5 * (d_pg.mean() + d_gp.mean()), config.percentiles)
        angles = _orientation_errors(pred_xyz, pred_dir, gt_xyz, gt_dir, config.max_dist_m).numpy()
        out["err_ori"] = _stats([angles], angles.mean() if len(angles) else float("nan"), config.percentiles)
    else:
        out["cd_point"], out["err_ori"] = dict(nan), dict(nan)
    if bool(pred_seg.valid.any()) and bool(gt_seg.valid.any()):
        d_pg = segment_distances(pred_seg, gt_seg)[0].numpy()
        d_gp = segment_distances(gt_seg, pred_seg)[0].numpy()
        d_pg, d_gp = d_pg[pred_seg.valid.any(-1)[0].numpy()], d_gp[gt_seg.valid.any(-1)[0].numpy()]
        out["cd_strand"] = _stats([d_pg, d_gp], 0.5 * (d_pg.mean() + d_gp.mean()), config.percentiles)
    else:
        out["cd_strand"] = dict(nan)
    return out


def _keep_segments(seg: Segments, keep: np.ndarray) -> Segments:
    k = torch.as_tensor(keep)
    return Segments(vertices=seg.vertices[:, k], valid=seg.valid[:, k])


def summary(
    pred_xyz: Array,
    pred_dir: Array,
    gt_xyz: Array,
    gt_dir: Array,
    stroke: Stroke | None = None,
    config: MetricsConfig = MetricsConfig(),
) -> dict[str, dict[str, dict[str, float]]]:
    """All metrics of one prediction against its ground truth, with percentiles, over the whole state ("all")
    and, given the stroke, over the near-motion region ("near").

    Inputs are oriented point clouds (the paper's protocol: 2K points each, `grid_to_points`); strand segments
    are traced from them with `trace_point_segments(config.segments)`. Returns
    {"all": {"cd_point": {"mean", "p50", "p75", "p90", "p95"}, "err_ori": {...}, "cd_strand": {...},
    "counts": {...}}, "near": {...}} (floats; NaN where a region holds no point or segment).
    """
    arrays = []
    for name, x in (("pred_xyz", pred_xyz), ("pred_dir", pred_dir), ("gt_xyz", gt_xyz), ("gt_dir", gt_dir)):
        a = (x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)).astype(np.float64)
        if a.ndim != 2 or a.shape[-1] != 3 or len(a) == 0:
            raise MetricError(f"summary: expected {name} [n>=1, 3], received shape {a.shape}")
        arrays.append(a)
    pxyz, pdir, gxyz, gdir = arrays
    if pdir.shape != pxyz.shape or gdir.shape != gxyz.shape:
        raise MetricError(
            f"summary: xyz and dir shapes differ: pred {pxyz.shape} {pdir.shape}, gt {gxyz.shape} {gdir.shape}"
        )
    pseg = _as_cpu64(trace_point_segments(pxyz, pdir, config.segments))
    gseg = _as_cpu64(trace_point_segments(gxyz, gdir, config.segments))
    pseg = Segments(vertices=pseg.vertices[None], valid=pseg.valid[None])
    gseg = Segments(vertices=gseg.vertices[None], valid=gseg.valid[None])
    result = {"all": _region_metrics(pxyz, pdir, gxyz, gdir, pseg, gseg, config)}
    if stroke is not None:

        def near(points: np.ndarray) -> np.ndarray:
            return distance_to_tool_path(points, stroke, config.near_poses) <= config.near_radius_m

        pk, gk = near(pxyz), near(gxyz)
        ps = _keep_segments(pseg, near(pseg.anchors()[0].numpy()))
        gs = _keep_segments(gseg, near(gseg.anchors()[0].numpy()))
        result["near"] = _region_metrics(pxyz[pk], pdir[pk], gxyz[gk], gdir[gk], ps, gs, config)
    return result


def _as_cpu64(seg: Segments) -> Segments:
    return Segments(vertices=seg.vertices.detach().cpu().to(torch.float64), valid=seg.valid.detach().cpu())
