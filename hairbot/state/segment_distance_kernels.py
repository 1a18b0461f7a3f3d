"""Warp kernel of CD_strand's inner distance: for chosen source segments A, min over a list of target segments
G of D(A, G), the mean over A's valid vertices of the distance to G's nearest edge (point-to-segment).

`hairbot.metrics.segment_distances` prepares the target edges and picks each source's bounding-sphere
candidates, then calls `min_distances` over them, and again over every target for the rows whose bound
check fails, as for the torch path. The kernel (`min_distances`) evaluates D with the arithmetic of the torch
path (`hairbot.metrics._mean_edge_distance`): t = (x - a).u / max(|u|^2, 1e-30) where |u|^2 > 0, else 0,
clamped to [0, 1]; the squared residual |x - a - t u|^2 plus the edge's `far` padding term (1e6 m^2 on
padding edges, 0 on real ones, the zero-length edge of a one-vertex segment included); its smallest over
every edge, clamped at 0 and square-rooted; averaged over the valid vertices.

Unlike the torch path it does not evaluate every listed target: given lower bounds of D (the bounding-sphere
bounds `segment_distances` already has), a target whose bound is >= the best D so far is skipped, and a
target's sum stops once its partial mean reaches that best. Both can only drop values >= the minimum, so
the minimum is the same number, under the premise the redo rule already rests on (bound <= D as computed).

One thread per source row, no atomics: deterministic, and the same code on "cpu" and "cuda:N". The scalar
type follows the inputs (float32 or float64). Arrays come from torch and the result goes back to it as
views (`wp.from_torch`, no copies); on CUDA the kernel runs on torch's current stream. Lengths in metres,
squared lengths in m^2.
"""

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch
import warp as wp

__all__ = ["min_distances", "runs_on"]

wp.set_module_options({"enable_backward": False})  # forward only: half the compile time


@contextmanager
def _quiet() -> Iterator[None]:
    """Warp's start-up banner and "Module ... load" lines (both on stdout, where a tool's machine-readable
    output goes) off while Warp initialises and loads this kernel; warnings and errors still show. The
    caller's log level is restored after."""
    level = wp.config.log_level
    wp.config.log_level = max(level, wp.LOG_WARNING)
    try:
        yield
    finally:
        wp.config.log_level = level


@wp.func
def _nearest_edge_d2(
    p: Any,
    start: wp.array3d(dtype=Any),
    vector: wp.array3d(dtype=Any),
    length2: wp.array3d(dtype=Any),
    far: wp.array3d(dtype=Any),
    bt: int,
    g: int,
):
    """Smallest over the edges of target (bt, g), padding included, of |p - a - t u|^2 + far, m^2."""
    zero = length2.dtype(0.0)
    one = length2.dtype(1.0)
    tiny = length2.dtype(1.0e-30)
    best = zero
    for e in range(start.shape[2]):
        r = p - start[bt, g, e]
        u = vector[bt, g, e]
        uu = length2[bt, g, e]
        t = zero
        if uu > zero:
            t = wp.clamp(wp.dot(r, u) / wp.max(uu, tiny), zero, one)
        r = r - t * u  # the residual itself, not |x - a|^2 - (...): no cancellation on the line
        d2 = wp.dot(r, r) + far[bt, g, e]
        if e == 0 or d2 < best:
            best = d2
    return best


@wp.func
def _mean_edge_distance(
    x: wp.array3d(dtype=Any),
    x_valid: wp.array3d(dtype=wp.bool),
    bs: int,
    m: int,
    count: Any,
    start: wp.array3d(dtype=Any),
    vector: wp.array3d(dtype=Any),
    length2: wp.array3d(dtype=Any),
    far: wp.array3d(dtype=Any),
    bt: int,
    g: int,
    stop: Any,
):
    """D(source (bs, m), target (bt, g)), m, for a source of `count` valid vertices (NaN when 0). The sum
    stops early once the running sum / count reaches `stop`; that value is returned, <= D and >= stop."""
    zero = length2.dtype(0.0)
    total = zero
    for i in range(x.shape[2]):
        if x_valid[bs, m, i]:
            total += wp.sqrt(wp.max(_nearest_edge_d2(x[bs, m, i], start, vector, length2, far, bt, g), zero))
            if total / count >= stop:  # the terms left are >= 0: D >= stop already
                break
    return total / count


@wp.func
def _valid_count(x_valid: wp.array3d(dtype=wp.bool), bs: int, m: int, one: Any):
    """Number of valid vertices of source (bs, m), in the type of `one`."""
    count = one - one
    for i in range(x_valid.shape[2]):
        if x_valid[bs, m, i]:
            count += one
    return count


@wp.kernel
def _min_distance_kernel(
    x: wp.array3d(dtype=Any),
    x_valid: wp.array3d(dtype=wp.bool),
    start: wp.array3d(dtype=Any),
    vector: wp.array3d(dtype=Any),
    length2: wp.array3d(dtype=Any),
    far: wp.array3d(dtype=Any),
    rows_b: wp.array(dtype=wp.int64),
    rows_m: wp.array(dtype=wp.int64),
    targets: wp.array2d(dtype=wp.int64),
    bounds: wp.array2d(dtype=Any),
    upper: wp.array(dtype=Any),
    out: wp.array(dtype=Any),
):
    r = wp.tid()
    b = int(rows_b[r])
    m = int(rows_m[r])
    bs = wp.min(b, x.shape[0] - 1)
    bt = wp.min(b, start.shape[0] - 1)
    count = _valid_count(x_valid, bs, m, out.dtype(1.0))
    best = upper[r]
    for k in range(targets.shape[1]):
        # A lower bound >= best (+inf: a target with no vertex) cannot give a smaller D: skipped.
        if bounds[r, k] < best or wp.isnan(bounds[r, k]):
            g = int(targets[r, k])
            d = _mean_edge_distance(x, x_valid, bs, m, count, start, vector, length2, far, bt, g, best)
            if wp.isnan(d):  # NaN wins, as in torch's amin
                best = d
                break
            if d < best:
                best = d
    out[r] = best


_RUNS_ON: dict[torch.device, bool] = {}


def runs_on(device: torch.device | str) -> bool:
    """Whether these kernels run on a torch device: the CPU, and every CUDA device Warp sees; not other device
    types, nor anything when Warp fails to initialise. Initialises Warp quietly on the first call."""
    device = torch.device(device)
    if device.type == "cuda" and device.index is None:
        device = torch.device("cuda", torch.cuda.current_device())
    if device not in _RUNS_ON:
        try:
            with _quiet():
                wp.init()
            if device.type == "cpu":
                _RUNS_ON[device] = True
            elif device.type == "cuda":
                _RUNS_ON[device] = device.index < wp.get_cuda_device_count()
            else:
                _RUNS_ON[device] = False
        except (RuntimeError, OSError) as error:  # no usable native library
            warnings.warn(f"CD_strand's Warp kernels are unavailable on {device}: {error}", stacklevel=2)
            _RUNS_ON[device] = False
    return _RUNS_ON[device]


def _vec(t: torch.Tensor) -> wp.array:
    """[..., 3] float tensor -> Warp array of vec3 over the leading dims (a view unless the 3 are strided)."""
    if t.stride(-1) != 1:
        t = t.contiguous()
    return wp.from_torch(t, dtype=wp.vec3d if t.dtype == torch.float64 else wp.vec3f)


def min_distances(
    x: torch.Tensor,
    x_valid: torch.Tensor,
    start: torch.Tensor,
    vector: torch.Tensor,
    length2: torch.Tensor,
    far: torch.Tensor,
    rows_b: torch.Tensor,
    rows_m: torch.Tensor,
    targets: torch.Tensor,
    bounds: torch.Tensor,
    upper: torch.Tensor,
) -> torch.Tensor:
    """min(upper[r], min over k of D(source A_r, target targets[r, k])) for chosen source segments A_r, m.

    x [Bs, Ms, L, 3] m and x_valid [Bs, Ms, L] bool: the source segments; start, vector [Bt, Mt, E, 3] m,
    length2, far [Bt, Mt, E] m^2: the target edges (as `hairbot.metrics` builds them); Bs and Bt are B or 1
    (broadcast). rows_b, rows_m [R] int64: batch and segment index of each chosen source (the batch index also
    picks the target set when Bt > 1); targets [R, K] int64: target segment indices; bounds [R, K]: lower
    bounds of their D, +inf for a target with no vertex; upper [R] m: +inf, or a D already known for the row.
    -> [R] m, x's dtype and device: NaN for a source with no valid vertex (and a finite bound).

    Exactly the minimum of the D as evaluated one by one, without evaluating them all: a target whose bound is
    already >= the best D so far is skipped, and one stops being summed once its partial mean reaches that
    best (both could only give values >= it).
    """
    out = torch.empty(rows_b.shape, dtype=x.dtype, device=x.device)
    inputs = [_vec(x), wp.from_torch(x_valid), _vec(start), _vec(vector), wp.from_torch(length2), wp.from_torch(far)]
    for t, dtype in ((rows_b, torch.int64), (rows_m, torch.int64), (targets, torch.int64), (bounds, x.dtype)):
        inputs.append(wp.from_torch(t.to(dtype)))
    inputs += [wp.from_torch(upper.to(x.dtype)), wp.from_torch(out)]
    if out.numel():
        device = wp.device_from_torch(x.device)
        stream = wp.stream_from_torch(torch.cuda.current_stream(x.device)) if x.is_cuda else None
        with _quiet():
            wp.launch(_min_distance_kernel, dim=out.shape, inputs=inputs, device=device, stream=stream)
    return out
