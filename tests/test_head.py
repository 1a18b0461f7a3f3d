"""The mannequin head: mesh, signed distance grid and regions agree with the one implicit source."""

from __future__ import annotations

import numpy as np

from hairbot.head import (
    EYE_CENTERS,
    HeadRegion,
    default_head,
    head_regions,
    mannequin_implicit,
)


def test_size_matches_the_paper_mannequin():
    lo, hi = default_head().bounds
    width, depth, height = hi - lo
    assert 0.17 < width < 0.21 and 0.22 < depth < 0.27 and 0.28 < height < 0.32, (width, depth, height)


def test_mesh_is_watertight_and_outward():
    head = default_head()
    edges = np.sort(head.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all(), "every edge must be shared by exactly two triangles"
    tri = head.vertices[head.faces].astype(np.float64)
    signed_volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert 3.0e-3 < signed_volume < 6.0e-3, f"outward-wound volume {signed_volume:.5f} m^3"


def test_sdf_grid_agrees_with_the_implicit_and_the_mesh():
    head = default_head()
    rng = np.random.default_rng(0)
    lo, hi = head.bounds
    points = rng.uniform(lo - 0.02, hi + 0.02, size=(4000, 3))
    implicit = mannequin_implicit(points)
    sdf = head.sdf(points)
    clear = np.abs(implicit) > 0.003
    assert (np.sign(sdf[clear]) == np.sign(implicit[clear])).all()
    # Mesh vertices lie on the zero level of the grid (to a fraction of the grid spacing).
    verts = head.vertices[rng.choice(len(head.vertices), 2000, replace=False)]
    on_surface = np.abs(head.sdf(verts))
    # Trilinear sampling rounds the neck's sharp rim; elsewhere the zero level sits on the mesh.
    assert np.percentile(on_surface, 99) < 0.1 * head.voxel and on_surface.max() < 0.5 * head.voxel
    # Off the surface the grid holds a Euclidean distance: moving along the normal by d changes it by d
    # (except in the few concave spots, around the ears and the nose, where another part is nearer).
    normals = head.sdf_gradient(verts)
    err = np.abs(head.sdf(verts + 0.004 * normals) - 0.004)
    assert np.mean(err < 3e-4) > 0.97 and err.max() < 0.004


def test_regions_mark_scalp_face_eyes_ears():
    head = default_head()
    assert head_regions(np.array([[0.0, 0.0, 0.117]]))[0] == HeadRegion.SCALP
    assert (head_regions(EYE_CENTERS) == HeadRegion.EYE).all()
    rng = np.random.default_rng(1)
    for region in (HeadRegion.SCALP, HeadRegion.FACE, HeadRegion.EAR):
        points, normals = head.sample_surface(500, rng, region)
        assert (head_regions(points) == region).mean() > 0.95, region
        assert np.abs(head.sdf(points)).max() < 0.5 * head.voxel
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    scalp, _ = head.sample_surface(500, rng, HeadRegion.SCALP)
    assert scalp[:, 2].min() > -0.07 and scalp[:, 2].mean() > 0.04


def test_sdf_grid_is_finite():
    assert np.isfinite(default_head().sdf_grid).all()


def test_sdf_lower_bound_never_exceeds_the_sdf_and_head_penetration_is_exact():
    """The coarse block minima bound the trilinear field from below everywhere (inside the grid and outside,
    where both clamp), and head_penetration, which samples only the points the bound does not clear, returns
    the brute-force value."""
    from hairbot.sim import checks

    head = default_head()
    rng = np.random.default_rng(0)
    lo = head.origin - 0.05
    hi = head.origin + head.voxel * (np.array(head.sdf_grid.shape) - 1) + 0.05
    points = rng.uniform(lo, hi, (200_000, 3))
    bound, value = head.sdf_lower_bound(points), head.sdf(points)
    assert (bound <= value).all()
    assert 0.02 < (bound < 0).mean() < 0.3  # not vacuous: most points are settled by the bound
    surface, normals = head.sample_surface(2000, rng)
    for depth in (0.0, 0.001, 0.004):  # strands with their tips on, 1 mm and 4 mm inside the head
        strands = surface[:, None] + normals[:, None] * np.linspace(0.05, -depth, 12)[None, :, None]
        brute = max(0.0, -head.sdf(strands[:, 2:].reshape(-1, 3)).min())
        assert checks.head_penetration(head, strands) == brute
        assert brute < 0.5 * head.voxel if depth == 0.0 else brute > 0.5 * depth
