"""The head and comb colliders' bounds and margins: no contact the full test finds is ever skipped."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from hairbot.head import default_head


def test_head_slack_bounds_hold_against_brute_force_samples_of_the_distance_grid():
    """A particle within its slack skips the head's distance field: sound only if the sampled distance changes
    no faster than the Lipschitz bound, and points outside the grid are at least the boundary clearance away."""
    from hairbot.sim.rest_data import distance_grid_bounds

    head = default_head()
    lipschitz, boundary = distance_grid_bounds(head.sdf_grid, head.voxel)
    assert lipschitz >= np.sqrt(3.0) and boundary > 0.0
    rng = np.random.default_rng(0)
    lo, hi = head.origin, head.origin + head.voxel * (np.array(head.sdf_grid.shape) - 1)
    a = rng.uniform(lo, hi, (20000, 3))
    b = np.clip(a + rng.normal(0.0, 0.004, a.shape), lo, hi)
    change = np.abs(head.sdf(a) - head.sdf(b))
    assert (change <= lipschitz * np.linalg.norm(a - b, axis=1) + 1e-9).all()
    g = head.sdf_grid
    for face in (g[0], g[-1], g[:, 0], g[:, -1], g[:, :, 0], g[:, :, -1]):
        assert face.min() >= boundary
    # Steep grids (not exact distances) get a larger bound.
    steep, _ = distance_grid_bounds(3.0 * g, head.voxel)
    assert steep == pytest.approx(3.0 * lipschitz)


def test_comb_slack_never_skips_a_contact_the_full_test_finds():
    """`tool_slack` lets a particle skip the comb test while it stays within the slack of its substep-start
    position: check against the full continuous test on random particles around a moving, turning comb."""
    import warp as wp

    from hairbot.sim import kernels

    @wp.kernel
    def probe(
        xs: wp.array(dtype=wp.vec3),
        xp: wp.array(dtype=wp.vec3),
        tip0: wp.vec3,
        axis0: wp.vec3,
        tip1: wp.vec3,
        axis1: wp.vec3,
        tool: kernels.ToolCollider,
        radius: float,
        slack: wp.array(dtype=float),
        hit: wp.array(dtype=int),
    ):
        i = wp.tid()
        slack[i] = kernels.tool_slack(xs[i], tool, tip0, axis0, tip1, axis1, radius)
        _, _, _, h = kernels.tool_contact(xp[i], xs[i], tool, tip0, axis0, tip1, axis1, radius, i)
        hit[i] = int(h)

    rng = np.random.default_rng(0)
    n = 40000
    tool = kernels.ToolCollider()
    tool.radius, tool.length, tool.friction = 0.004, 0.16, 0.3
    tool.slack = wp.full(n, -1.0, dtype=float, device="cpu")  # -1: the probe's contact test never skips
    axis0 = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    axis1 = np.array([0.1, 0.25, 1.0]) / np.linalg.norm([0.1, 0.25, 1.0])  # turned ~6 degrees
    tip0, tip1 = np.zeros(3), np.array([0.004, -0.002, 0.001])  # moved 4.6 mm in the substep
    xs = rng.uniform([-0.03, -0.03, -0.02], [0.03, 0.03, 0.05], (n, 3))
    xp = xs + rng.normal(0.0, 0.006, (n, 3))
    slack = wp.zeros(n, dtype=float, device="cpu")
    hit = wp.zeros(n, dtype=int, device="cpu")
    vec = lambda a: wp.vec3(*a.astype(np.float32))  # noqa: E731
    wp.launch(
        probe,
        n,
        inputs=[
            wp.array(xs, dtype=wp.vec3, device="cpu"),
            wp.array(xp, dtype=wp.vec3, device="cpu"),
            vec(tip0),
            vec(axis0),
            vec(tip1),
            vec(axis1),
            tool,
            0.005,
            slack,
            hit,
        ],
        device="cpu",
    )
    skip = np.linalg.norm(xp - xs, axis=1) < slack.numpy()
    hits = hit.numpy().astype(bool)
    assert skip.sum() > n // 4 and hits.sum() > 100  # both cases well represented
    assert not (skip & hits).any()


def test_comb_margins_never_skip_a_segment_the_full_test_corrects():
    """A segment whose ends' `comb_margin`s exceed its length skips the segment-vs-comb test: check against
    the full test on random segments around a moving, turning comb, and that the bound is not vacuous."""
    import warp as wp

    from hairbot.sim import kernels

    @wp.kernel
    def probe(
        xs: wp.array(dtype=wp.vec3),
        x: wp.array(dtype=wp.vec3),
        tip0: wp.vec3,
        axis0: wp.vec3,
        tip1: wp.vec3,
        axis1: wp.vec3,
        tool: kernels.ToolCollider,
        radius: float,
        inv_mass: wp.array(dtype=float),
        skip: wp.array(dtype=int),
        hit: wp.array(dtype=int),
    ):
        k = wp.tid()
        i, j = 2 * k, 2 * k + 1
        mi = kernels.comb_margin(x[i], xs[i], kernels.tool_slack(xs[i], tool, tip0, axis0, tip1, axis1, radius))
        mj = kernels.comb_margin(x[j], xs[j], kernels.tool_slack(xs[j], tool, tip0, axis0, tip1, axis1, radius))
        skip[k] = int(kernels.segment_clear_of_comb(mi, mj, wp.length(x[j] - x[i])))
        hit[k] = int(kernels.collide_tool_segment(x, inv_mass, i, j, tool, tip1, axis1, radius))

    rng = np.random.default_rng(1)
    n = 40000  # segments
    tool = kernels.ToolCollider()
    tool.radius, tool.length, tool.friction = 0.004, 0.16, 0.3
    axis0 = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    axis1 = np.array([0.1, 0.25, 1.0]) / np.linalg.norm([0.1, 0.25, 1.0])
    tip0, tip1 = np.zeros(3), np.array([0.004, -0.002, 0.001])
    # Half at random, half passing the comb's core at 0.5-2 contact distances with both ends farther off:
    # the cases where the ends' clearances alone would wrongly clear the segment.
    reach = tool.radius + 0.005
    ends = rng.uniform([-0.03, -0.03, -0.02], [0.03, 0.03, 0.05], (n // 2, 1, 3))
    ends = np.concatenate([ends, ends + rng.normal(0.0, 0.004, (n // 2, 1, 3))], axis=1)
    side = np.cross(axis1, rng.normal(size=(n // 2, 3)))
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    along = np.cross(axis1, side)
    middle = (
        tip1 + axis1 * rng.uniform(0.0, tool.length, (n // 2, 1)) + side * rng.uniform(0.5, 2.0, (n // 2, 1)) * reach
    )
    passing = np.stack(
        [
            middle - along * rng.uniform(0.002, 0.04, (n // 2, 1)),
            middle + along * rng.uniform(0.002, 0.04, (n // 2, 1)),
        ],
        axis=1,
    )
    x = np.concatenate([ends, passing]).reshape(2 * n, 3)
    xs = x - rng.normal(0.0, 0.001, x.shape)  # where they started the substep
    skip = wp.zeros(n, dtype=int, device="cpu")
    hit = wp.zeros(n, dtype=int, device="cpu")
    vec = lambda a: wp.vec3(*a.astype(np.float32))  # noqa: E731
    wp.launch(
        probe,
        n,
        inputs=[
            wp.array(xs, dtype=wp.vec3, device="cpu"),
            wp.array(x, dtype=wp.vec3, device="cpu"),
            vec(tip0),
            vec(axis0),
            vec(tip1),
            vec(axis1),
            tool,
            0.005,
            wp.ones(2 * n, dtype=float, device="cpu"),
            skip,
            hit,
        ],
        device="cpu",
    )
    skips, hits = skip.numpy().astype(bool), hit.numpy().astype(bool)
    assert skips.sum() > n // 4 and hits.sum() > 100  # both cases well represented
    assert not (skips & hits).any()
