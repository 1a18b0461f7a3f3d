"""Geometry helpers of the strand kernels: pose and axis interpolation, closest points, the head's distance
grid. Lengths in metres."""

import warp as wp

EPS = 1.0e-9
"""Below this a length (m) or squared length counts as zero."""


@wp.func
def pose_lerp(a: wp.transform, b: wp.transform, t: float) -> wp.transform:
    """The pose a fraction t of the way from a to b (translation lerped, rotation slerped)."""
    pa = wp.transform_get_translation(a)
    pb = wp.transform_get_translation(b)
    q = wp.quat_slerp(wp.transform_get_rotation(a), wp.transform_get_rotation(b), t)
    return wp.transform(pa + (pb - pa) * t, q)


@wp.func
def rotate_between(v: wp.vec3, a: wp.vec3, b: wp.vec3) -> wp.vec3:
    """Rotate v by the shortest rotation taking unit a onto unit b (Rodrigues; a == -b is left unrotated)."""
    k = wp.cross(a, b)
    c = wp.dot(a, b)
    if c < -0.999999:
        return v
    return v * c + wp.cross(k, v) + k * (wp.dot(k, v) / (1.0 + c))


@wp.func
def is_finite3(v: wp.vec3) -> bool:
    """Whether all three components of v are finite."""
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def lerp_axis(a: wp.vec3, b: wp.vec3, t: float) -> wp.vec3:
    """The unit axis a fraction t of the way from unit a to unit b (normalised lerp; b where they cancel)."""
    m = a + (b - a) * t
    n = wp.length(m)
    if n < EPS:
        return b
    return m / n


@wp.func
def closest_on_segment(p: wp.vec3, a: wp.vec3, axis: wp.vec3, length: float) -> wp.vec3:
    """The point of segment a + s axis, s in [0, length] (unit axis), nearest to p."""
    return a + axis * wp.clamp(wp.dot(p - a, axis), 0.0, length)


@wp.func
def segment_segment_params(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3) -> wp.vec2:
    """Parameters (s, t) of the closest points p1 + s (q1 - p1), p2 + t (q2 - p2) (Ericson 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = float(0.0)
    t = float(0.0)
    if a <= EPS and e <= EPS:
        return wp.vec2(0.0, 0.0)
    if a <= EPS:
        t = wp.clamp(f / e, 0.0, 1.0)
        return wp.vec2(0.0, t)
    c = wp.dot(d1, r)
    if e <= EPS:
        s = wp.clamp(-c / a, 0.0, 1.0)
        return wp.vec2(s, 0.0)
    b = wp.dot(d1, d2)
    denom = a * e - b * b
    if denom > EPS:
        s = wp.clamp((b * f - c * e) / denom, 0.0, 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = wp.clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = wp.clamp((b - c) / a, 0.0, 1.0)
    return wp.vec2(s, t)


@wp.func
def sdf_sample(sdf: wp.array3d(dtype=float), origin: wp.vec3, inv_voxel: float, p: wp.vec3) -> wp.vec4:
    """Trilinear value and gradient (x, y, z, value) of the head's signed distance grid at p (head frame).
    Outside the grid the value is a large positive distance."""
    g = (p - origin) * inv_voxel
    nx = sdf.shape[0]
    ny = sdf.shape[1]
    nz = sdf.shape[2]
    # Written as "inside" tests so that a non-finite point (every comparison false) also counts as outside.
    inside_x = g[0] >= 0.0 and g[0] <= float(nx - 1)
    inside_y = g[1] >= 0.0 and g[1] <= float(ny - 1)
    inside_z = g[2] >= 0.0 and g[2] <= float(nz - 1)
    if not (inside_x and inside_y and inside_z):
        return wp.vec4(0.0, 0.0, 0.0, 1.0e3)
    i = wp.min(int(g[0]), nx - 2)
    j = wp.min(int(g[1]), ny - 2)
    k = wp.min(int(g[2]), nz - 2)
    fx = g[0] - float(i)
    fy = g[1] - float(j)
    fz = g[2] - float(k)
    c000 = sdf[i, j, k]
    c100 = sdf[i + 1, j, k]
    c010 = sdf[i, j + 1, k]
    c110 = sdf[i + 1, j + 1, k]
    c001 = sdf[i, j, k + 1]
    c101 = sdf[i + 1, j, k + 1]
    c011 = sdf[i, j + 1, k + 1]
    c111 = sdf[i + 1, j + 1, k + 1]
    c00 = c000 + (c100 - c000) * fx
    c10 = c010 + (c110 - c010) * fx
    c01 = c001 + (c101 - c001) * fx
    c11 = c011 + (c111 - c011) * fx
    c0 = c00 + (c10 - c00) * fy
    c1 = c01 + (c11 - c01) * fy
    value = c0 + (c1 - c0) * fz
    gx0 = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * fy
    gx1 = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * fy
    gx = gx0 + (gx1 - gx0) * fz
    gy = (c10 - c00) + ((c11 - c01) - (c10 - c00)) * fz
    gz = c1 - c0
    return wp.vec4(gx * inv_voxel, gy * inv_voxel, gz * inv_voxel, value)
