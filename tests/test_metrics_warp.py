"""CD_strand's Warp kernel (`hairbot.state.segment_distance_kernels`) against the torch path and the brute-force
reference: padding, one-vertex and empty segments, batches, source / target broadcasting, both float types."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from hairbot.metrics import MetricError, cd_strand_batched, segment_distances
from hairbot.state import Segments
from hairbot.state import segment_distance_kernels as kernels
from tests import _reference_metrics as ref
from tests.test_metrics import random_polylines


def packed(sets: list[list[np.ndarray]], dtype: torch.dtype, empty: tuple[int, ...] = ()) -> Segments:
    """Polyline sets -> one batched `Segments` [B, M, L, 3] padded to the longest; the segments in `empty` of
    every set get no valid vertex (their padding vertices are left where they were)."""
    parts = [Segments.from_polylines(s, dtype=dtype) for s in sets]
    m, length = max(p.vertices.shape[0] for p in parts), max(p.vertices.shape[1] for p in parts)
    vertices = torch.zeros(len(parts), m, length, 3, dtype=dtype)
    valid = torch.zeros(len(parts), m, length, dtype=torch.bool)
    for b, p in enumerate(parts):
        vertices[b, : p.vertices.shape[0], : p.vertices.shape[1]] = p.vertices
        valid[b, : p.valid.shape[0], : p.valid.shape[1]] = p.valid
    valid[:, list(empty)] = False
    return Segments(vertices=vertices, valid=valid)


def expected_min_distances(source: Segments, target: Segments) -> np.ndarray:
    """Brute force: [B, Ms] with NaN for a source with no vertex, inf when the target has none."""
    batch = max(source.vertices.shape[0], target.vertices.shape[0])
    out = np.full((batch, source.vertices.shape[1]), np.nan)
    for b in range(batch):
        src = source.vertices[min(b, source.vertices.shape[0] - 1)].double().numpy()
        src_ok = source.valid[min(b, source.valid.shape[0] - 1)].numpy()
        tgt = Segments(
            vertices=target.vertices[min(b, target.vertices.shape[0] - 1)].double(),
            valid=target.valid[min(b, target.valid.shape[0] - 1)],
        ).to_polylines()
        for m in range(len(src)):
            if src_ok[m].any():
                out[b, m] = min((ref.directed_strand_distance(src[m][src_ok[m]], t) for t in tgt), default=np.inf)
    return out


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("candidates", [1, 4, 32])
@pytest.mark.parametrize(("bs", "bt"), [(1, 1), (3, 3), (3, 1), (1, 3)])
def test_kernel_equals_torch_and_reference(dtype, candidates, bs, bt):
    rng = np.random.default_rng(10 + bs + 2 * bt)
    source = packed([random_polylines(rng, 30) for _ in range(bs)], dtype, empty=(3, 17))
    target = packed([random_polylines(rng, 25) for _ in range(bt)], dtype, empty=(0, 11))
    got = segment_distances(source, target, candidates=candidates, backend="warp")
    torch_path = segment_distances(source, target, candidates=candidates, backend="torch")
    assert got.dtype == dtype and got.shape == torch_path.shape == (max(bs, bt), 30)
    rtol = 1e-12 if dtype == torch.float64 else 2e-6
    np.testing.assert_allclose(got.numpy(), torch_path.numpy(), rtol=rtol, atol=1e-15)
    expected = expected_min_distances(source, target)
    assert np.isnan(got.numpy()[:, [3, 17]]).all() and not np.isnan(got.numpy()[:, 4]).any()
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-12 if dtype == torch.float64 else 1e-4, atol=1e-15)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_cd_strand_batched_kernel_equals_torch_and_reference(dtype):
    rng = np.random.default_rng(11)
    gt = random_polylines(rng, 20)
    items = [random_polylines(rng, 20) for _ in range(4)]
    pred = packed(items, dtype)
    goal = Segments.from_polylines(gt, dtype=dtype)
    f64 = dtype == torch.float64
    got = cd_strand_batched(pred, goal, backend="warp")
    np.testing.assert_allclose(
        got.numpy(), cd_strand_batched(pred, goal, backend="torch").numpy(), rtol=1e-12 if f64 else 2e-6
    )
    np.testing.assert_allclose(got.numpy(), [ref.cd_strand(i, gt) for i in items], rtol=1e-12 if f64 else 1e-4)
    single = cd_strand_batched(packed(items[:1], dtype), goal, backend="warp")
    assert float(single[0]) == pytest.approx(float(got[0]), rel=1e-12 if f64 else 1e-6)


def test_one_vertex_segments_and_targets_without_vertices():
    point, line = np.array([[0.0, 1.0, 0.0]]), np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    source = packed([[point, line]], torch.float64)
    target = packed([[line, point]], torch.float64)
    # Source point and line each have their twin in the target.
    assert segment_distances(source, target, backend="warp")[0].tolist() == [0.0, 0.0]
    # Without the target point: the source point is 1 m above the line's middle.
    no_point = packed([[line, point]], torch.float64, empty=(1,))
    assert segment_distances(source, no_point, backend="warp")[0].tolist() == pytest.approx([1.0, 0.0])
    # Without the target line: the line's two vertices are sqrt(2) m from the point (a zero-length edge).
    no_line = packed([[line, point]], torch.float64, empty=(0,))
    assert segment_distances(source, no_line, backend="warp")[0].tolist() == pytest.approx([0.0, math.sqrt(2.0)])
    nothing = packed([[line, point]], torch.float64, empty=(0, 1))
    assert torch.isinf(segment_distances(source, nothing, backend="warp")).all()
    assert torch.isinf(segment_distances(source, nothing, backend="torch")).all()


def test_expanded_inputs_are_read_in_place():
    """Broadcast views (stride 0 over the batch) go to the kernel as they are."""
    rng = np.random.default_rng(12)
    p = Segments.from_polylines(random_polylines(rng, 25), dtype=torch.float32)
    g = Segments.from_polylines(random_polylines(rng, 20), dtype=torch.float32)
    batch = Segments(vertices=p.vertices[None].expand(3, -1, -1, -1), valid=p.valid[None].expand(3, -1, -1))
    got = cd_strand_batched(batch, g, backend="warp")
    np.testing.assert_allclose(got.numpy(), cd_strand_batched(batch, g, backend="torch").numpy(), rtol=2e-6)
    assert float(got.max() - got.min()) == 0.0


def test_default_backend_is_the_kernel_on_cpu(monkeypatch):
    calls = []
    real = kernels.min_distances
    monkeypatch.setattr(kernels, "min_distances", lambda *a: calls.append(1) or real(*a))
    rng = np.random.default_rng(13)
    segment_distances(
        packed([random_polylines(rng, 10)], torch.float32), packed([random_polylines(rng, 10)], torch.float32)
    )
    assert calls
    assert kernels.runs_on("cpu") and not kernels.runs_on("meta")


def test_unknown_backend_lists_the_valid_ones():
    s = packed([[np.zeros((2, 3))]], torch.float64)
    with pytest.raises(MetricError, match="auto.*warp.*torch"):
        segment_distances(s, s, backend="numpy")


def test_warp_prints_nothing_on_stdout():
    code = (
        "import numpy as np; from hairbot.metrics import cd_strand; "
        "print(cd_strand([np.zeros((3, 3))], [np.ones((2, 3))]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert math.isfinite(float(done.stdout.strip())), f"stdout holds more than the result: {done.stdout!r}"


@pytest.mark.cuda
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_cuda_kernel_matches_cpu(dtype):
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA device")
    assert kernels.runs_on("cuda:0")
    rng = np.random.default_rng(14)
    source = packed([random_polylines(rng, 60) for _ in range(3)], dtype, empty=(5,))
    target = packed([random_polylines(rng, 50)], dtype, empty=(2,))
    cpu = segment_distances(source, target, candidates=4, backend="warp")

    def cuda(s: Segments) -> Segments:
        return Segments(vertices=s.vertices.to("cuda:0"), valid=s.valid.to("cuda:0"))

    got = segment_distances(cuda(source), cuda(target), candidates=4, backend="warp")
    assert got.device == torch.device("cuda:0")
    np.testing.assert_allclose(got.cpu().numpy(), cpu.numpy(), rtol=1e-12 if dtype == torch.float64 else 1e-6)
    both = cd_strand_batched(cuda(source), cuda(target), backend="warp")
    np.testing.assert_allclose(both.cpu().numpy(), cd_strand_batched(source, target, backend="warp").numpy(), rtol=1e-6)
