"""RGB-D views of simulated hair on the mannequin head, with strand-aligned shading, for perception on
simulated episodes (where the strands are the ground truth).

Not MuJoCo's renderer (`hairbot.scene.render`): that draws a strand as a few Phong-shaded capsules per segment
and needs an OpenGL context, while the orientation filters need the fibre texture a real wisp shows, and
perception must run headless on any CPU. Here, in numpy:

- head: sphere tracing of the head's signed distance grid (`hairbot.head.HeadModel.sdf`) from the camera, the
  rays that enter the grid's box; Lambert-shaded skin;
- hair: a simulated strand stands for a wisp of many real hairs, so each is drawn as `fibres` parallel lines
  spread over `wisp_width_m` across its projected direction, each with its own brightness; every segment is
  sampled at `sample_px` in the image and splatted into a z-buffer (the nearest sample wins a pixel, hair
  behind the head's surface is hidden);
- shading (Kajiya & Kay 1989): diffuse sqrt(1 - (T.L)^2), specular (1 - (T.H)^2)^(p/2) with T the strand
  tangent, L the light, H the half vector; a headlamp-like light near the camera;
- optional D405-like depth: noise sigma_z = z^2 sigma_d / (f B) (stereo depth: disparity noise sigma_d px,
  baseline B), holes at depth edges and at random.

`render_view` returns the `View` (RGB, depth, hair mask, intrinsics, pose) and the true per-pixel 2D strand
angle of the hair it shows, for testing orientation estimation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairbot.errors import ConfigError
from hairbot.head import HeadModel, default_head
from hairbot.perception.cameras import D405_BASELINE_M, Intrinsics, View, head_to_camera, pixel_rays

_SKIN = np.array([232.0, 196.0, 170.0])
_HAIR = np.array([0.45, 0.27, 0.12]) * 255.0
_BACKGROUND = np.array([235.0, 235.0, 238.0])


@dataclass(kw_only=True)
class RenderConfig:
    """How simulated hair is drawn."""

    wisp_width_m: float = 0.002
    """Width over which a strand's fibres spread, m."""
    fibres: int = 5
    """Parallel fibre lines drawn per strand."""
    sample_px: float = 0.5
    """Spacing of the splatted samples along a segment in the image, px."""
    light_cam: tuple[float, float, float] = (-0.3, -0.6, -1.0)
    """Direction toward the light in the camera frame (OpenCV: up-left of the camera), normalised."""
    ambient: float = 0.25
    """Ambient term of the hair and skin shading."""
    specular: float = 0.35
    """Weight of the Kajiya-Kay specular term (0..1 of full white)."""
    shininess: float = 40.0
    """Kajiya-Kay specular exponent."""
    colour_jitter: float = 0.15
    """Relative per-fibre brightness spread."""
    depth_noise: bool = False
    """D405-like depth noise and holes."""
    disparity_noise_px: float = 0.08
    """Stereo disparity noise of the depth model, px (at the full 1280 px width; scaled with the image)."""
    hole_fraction: float = 0.02
    """Fraction of pixels with no depth, at random (with depth_noise)."""
    edge_jump_m: float = 0.01
    """Depth steps larger than this between neighbours lose their depth on the far side (with depth_noise)."""
    seed: int = 0
    """Seed of the fibre brightness and the depth noise."""

    def validate(self) -> "RenderConfig":
        for name in ("wisp_width_m", "sample_px", "shininess"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"RenderConfig.{name}: expected a finite number > 0, got {value!r}")
        if not (isinstance(self.fibres, int) and 1 <= self.fibres <= 32):
            raise ConfigError(f"RenderConfig.fibres: expected an int in [1, 32], got {self.fibres!r}")
        for name in ("ambient", "specular", "colour_jitter", "hole_fraction"):
            value = getattr(self, name)
            if not (0.0 <= value <= 1.0):
                raise ConfigError(f"RenderConfig.{name}: expected in [0, 1], got {value!r}")
        if np.linalg.norm(self.light_cam) < 1e-9:
            raise ConfigError(f"RenderConfig.light_cam: expected a non-zero direction, got {self.light_cam}")
        return self


@dataclass
class RenderedView:
    """A rendered view and the truth behind it."""

    view: View
    """RGB, depth, hair mask, intrinsics and pose."""
    angle: np.ndarray
    """[H, W] float32 rad in [0, pi): the true 2D angle of the hair at each hair pixel (0 elsewhere)."""
    strand: np.ndarray
    """[H, W] int32: index of the strand seen at each pixel, -1 where none."""


def render_view(
    strands_head: np.ndarray,
    T_head_cam: np.ndarray,
    intrinsics: Intrinsics,
    config: RenderConfig | None = None,
    head: HeadModel | None = None,
    name: str = "view",
) -> RenderedView:
    """Render strands [S, N, 3] (m, head frame) on the head from a camera pose ([4, 4] T_head_cam)."""
    config = (config or RenderConfig()).validate()
    intrinsics.validate()
    head = head if head is not None else default_head()
    h, w = intrinsics.height, intrinsics.width
    rays = pixel_rays(intrinsics)  # [H, W, 3], z = 1
    head_depth, head_normal = _trace_head(head, T_head_cam, rays)
    hair = _splat_hair(np.asarray(strands_head, dtype=np.float64), T_head_cam, intrinsics, config, head_depth)

    light = np.asarray(config.light_cam, dtype=np.float64)
    light /= np.linalg.norm(light)
    rgb = np.empty((h, w, 3))
    rgb[:] = _BACKGROUND
    on_head = np.isfinite(head_depth)
    lambert = np.clip(head_normal @ light, 0.0, 1.0)
    rgb[on_head] = _SKIN * (config.ambient + (1 - config.ambient) * lambert[on_head, None])
    mask = hair.depth < np.where(on_head, head_depth, np.inf)
    rgb[mask] = hair.colour[mask]
    depth = np.where(mask, hair.depth, np.where(on_head, head_depth, 0.0))
    if config.depth_noise:
        depth = _d405_noise(depth, intrinsics, config)
    view = View(
        name=name,
        rgb=np.clip(rgb + 0.5, 0, 255).astype(np.uint8),
        depth=depth.astype(np.float32),
        mask=mask,
        intrinsics=intrinsics,
        T_head_cam=np.asarray(T_head_cam, dtype=np.float64),
    )
    angle = np.where(mask, hair.angle, 0.0).astype(np.float32)
    strand = np.where(mask, hair.strand, -1).astype(np.int32)
    return RenderedView(view=view, angle=angle, strand=strand)


def _trace_head(
    head: HeadModel, T_head_cam: np.ndarray, rays: np.ndarray, iterations: int = 48
) -> tuple[np.ndarray, np.ndarray]:
    """Sphere tracing of the head SDF: (depth [H, W] camera z m, inf where the ray misses; normal [H, W, 3] in
    the camera frame)."""
    h, w = rays.shape[:2]
    R, t = T_head_cam[:3, :3], T_head_cam[:3, 3]
    dirs = rays.reshape(-1, 3) / np.linalg.norm(rays.reshape(-1, 3), axis=1, keepdims=True)  # [P, 3] cam, unit
    dirs_head = dirs @ R.T
    lo = head.origin
    hi = head.origin + (np.array(head.sdf_grid.shape) - 1) * head.voxel
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs_head
        t0 = np.nanmax(np.minimum((lo - t) * inv, (hi - t) * inv), axis=1)
        t1 = np.nanmin(np.maximum((lo - t) * inv, (hi - t) * inv), axis=1)
    near = np.flatnonzero((t1 > np.maximum(t0, 0)) & np.isfinite(t0))
    dist = np.full(len(dirs), np.inf)
    s = np.maximum(t0[near], 0.0)
    active = np.ones(len(near), bool)
    hit = np.zeros(len(near), bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if not len(idx):
            break
        d = head.sdf(t + s[idx, None] * dirs_head[near[idx]])
        s[idx] += np.maximum(d, 2e-4)
        done = d < 2e-4
        hit[idx[done]] = True
        active[idx[done | (s[idx] > t1[near[idx]])]] = False
    dist[near[hit]] = s[hit]
    depth = (dist * dirs[:, 2]).reshape(h, w)  # ray length -> camera z
    normal = np.zeros((len(dirs), 3))
    if hit.any():
        p = t + dist[near[hit], None] * dirs_head[near[hit]]
        normal[near[hit]] = head.sdf_gradient(p, eps=0.002) @ R
    return depth, normal.reshape(h, w, 3)


@dataclass
class _HairLayer:
    depth: np.ndarray  # [H, W] camera z of the nearest hair sample, inf where none
    colour: np.ndarray  # [H, W, 3] float 0..255
    angle: np.ndarray  # [H, W] rad in [0, pi)
    strand: np.ndarray  # [H, W] int


def _splat_hair(
    strands: np.ndarray, T_head_cam: np.ndarray, K: Intrinsics, config: RenderConfig, head_depth: np.ndarray
) -> _HairLayer:
    h, w = K.height, K.width
    s_count, n = strands.shape[:2]
    cam = head_to_camera(strands, T_head_cam)  # [S, N, 3]
    a, b = cam[:, :-1].reshape(-1, 3), cam[:, 1:].reshape(-1, 3)  # segments [M, 3]
    seg_strand = np.repeat(np.arange(s_count), n - 1)
    keep = (a[:, 2] > 0.01) & (b[:, 2] > 0.01) & (np.linalg.norm(b - a, axis=1) > 1e-9)
    a, b, seg_strand = a[keep], b[keep], seg_strand[keep]
    zmin = np.minimum(a[:, 2], b[:, 2])
    length_px = np.linalg.norm(b - a, axis=1) * max(K.fx, K.fy) / zmin
    count = np.clip(np.ceil(length_px / config.sample_px).astype(np.int64), 1, 4096)
    seg = np.repeat(np.arange(len(a)), count)
    first = np.cumsum(count) - count
    frac = (np.arange(len(seg)) - first[seg] + 0.5) / count[seg]
    p = a[seg] + frac[:, None] * (b[seg] - a[seg])  # [Q, 3] samples, camera frame
    tangent = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)  # [M, 3]
    t3 = tangent[seg]
    u = K.fx * p[:, 0] / p[:, 2] + K.cx
    v = K.fy * p[:, 1] / p[:, 2] + K.cy
    # Projected direction d(u, v)/ds of the tangent at each sample.
    du = K.fx * (t3[:, 0] * p[:, 2] - p[:, 0] * t3[:, 2]) / p[:, 2] ** 2
    dv = K.fy * (t3[:, 1] * p[:, 2] - p[:, 1] * t3[:, 2]) / p[:, 2] ** 2
    norm2 = np.maximum(np.hypot(du, dv), 1e-12)
    du, dv = du / norm2, dv / norm2
    angle = np.arctan2(dv, du) % math.pi

    light = np.asarray(config.light_cam, dtype=np.float64)
    light /= np.linalg.norm(light)
    view_dir = -p / np.linalg.norm(p, axis=1, keepdims=True)
    half = light + view_dir
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    tl = t3 @ light
    th = np.einsum("ij,ij->i", t3, half)
    diffuse = np.sqrt(np.clip(1 - tl**2, 0, 1))
    spec = np.clip(1 - th**2, 0, 1) ** (config.shininess / 2)

    rng = np.random.default_rng(config.seed)
    brightness = 1.0 + config.colour_jitter * rng.uniform(-1, 1, size=(s_count, config.fibres))
    offsets = (np.arange(config.fibres) + 0.5) / config.fibres - 0.5  # [F] in (-0.5, 0.5)
    width_px = config.wisp_width_m * K.fx / p[:, 2]  # [Q]
    base = _HAIR * (config.ambient + (1 - config.ambient) * diffuse)[:, None]  # [Q, 3]
    strand_of = seg_strand[seg]

    depth = np.full(h * w, np.inf)
    colour = np.zeros((h * w, 3))
    out_angle = np.zeros(h * w)
    out_strand = np.full(h * w, -1, np.int64)
    pix_all, z_all, src_all, fib_all = [], [], [], []
    for f, off in enumerate(offsets):
        col = np.floor(u - dv * off * width_px).astype(np.int64)
        row = np.floor(v + du * off * width_px).astype(np.int64)
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        pix_all.append(row[inside] * w + col[inside])
        z_all.append(p[inside, 2])
        src_all.append(np.flatnonzero(inside))
        fib_all.append(np.full(int(inside.sum()), f))
    pix, z = np.concatenate(pix_all), np.concatenate(z_all)
    src, fib = np.concatenate(src_all), np.concatenate(fib_all)
    order = np.lexsort((z, pix))  # by pixel, nearest first
    pix, z, src, fib = pix[order], z[order], src[order], fib[order]
    first = np.ones(len(pix), bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, z, src, fib = pix[first], z[first], src[first], fib[first]
    visible = z < head_depth.reshape(-1)[pix] + 0.001  # hair on the scalp shows; hair behind the head does not
    pix, z, src, fib = pix[visible], z[visible], src[visible], fib[visible]
    depth[pix] = z
    shade = base[src] * brightness[strand_of[src], fib][:, None] + 255.0 * config.specular * spec[src, None]
    colour[pix] = shade
    out_angle[pix] = angle[src]
    out_strand[pix] = strand_of[src]
    return _HairLayer(
        depth=depth.reshape(h, w),
        colour=colour.reshape(h, w, 3),
        angle=out_angle.reshape(h, w),
        strand=out_strand.reshape(h, w),
    )


def _d405_noise(depth: np.ndarray, K: Intrinsics, config: RenderConfig) -> np.ndarray:
    """Stereo-like depth noise (sigma_z = z^2 sigma_d / (f B)), holes at depth edges and at random."""
    rng = np.random.default_rng(config.seed + 1)
    valid = depth > 0
    sigma_d = config.disparity_noise_px * K.width / 1280.0
    sigma = depth**2 * sigma_d / (K.fx * D405_BASELINE_M)
    out = np.where(valid, depth + sigma * rng.standard_normal(depth.shape), 0.0)
    padded = np.pad(np.where(valid, depth, np.inf), 1, mode="edge")
    nearest = np.minimum.reduce(
        [padded[1:-1, :-2], padded[1:-1, 2:], padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, 1:-1]]
    )
    edge = valid & (depth - nearest > config.edge_jump_m)  # the far side of a depth step
    holes = rng.random(depth.shape) < config.hole_fraction
    out[edge | holes] = 0.0
    return out
