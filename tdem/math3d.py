"""Small Taichi functions: quaternions (w, x, y, z) and the closest point on a triangle."""

import taichi as ti

vec3 = ti.types.vector(3, ti.f64)
vec4 = ti.types.vector(4, ti.f64)
mat3 = ti.types.matrix(3, 3, ti.f64)

# Closest-feature codes returned by closest_point_on_triangle.
REGION_FACE = 0
REGION_EDGE0 = 1  # edge v0-v1; REGION_EDGE0 + k is edge k (v0v1, v1v2, v2v0)
REGION_VERTEX0 = 4  # REGION_VERTEX0 + k is vertex k


@ti.func
def quat_mul(a: vec4, b: vec4) -> vec4:
    return vec4(
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )


@ti.func
def quat_to_matrix(q: vec4) -> mat3:
    w, x, y, z = q[0], q[1], q[2], q[3]
    return mat3(
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    )


@ti.func
def quat_from_rotation_vector(rv: vec3) -> vec4:
    """Unit quaternion of a rotation by |rv| [rad] about rv's direction (exact exponential map).

    A body turns by far less than 0.02 rad in one step; there cos(|rv|/2) and sin(|rv|/2)/|rv|
    are their Taylor series in |rv|^2 to the h^8 term (within 1 ulp of libm's, the next term
    below 1e-20), without the square root, sine, cosine and division that cost a one-sphere body
    ~40 ns per step (a third of the dense pile's body loop)."""
    angle2 = rv.dot(rv)
    c = 1.0
    s = 0.5
    if angle2 < 4.0e-4:
        h2 = 0.25 * angle2  # (half the angle)^2
        c = 1.0 + h2 * (-0.5 + h2 * (1.0 / 24.0 + h2 * (-1.0 / 720.0 + h2 * (1.0 / 40320.0))))
        s = 0.5 * (1.0 + h2 * (-1.0 / 6.0 + h2 * (1.0 / 120.0 + h2 * (-1.0 / 5040.0 + h2 * (1.0 / 362880.0)))))
    else:
        angle = ti.sqrt(angle2)
        c = ti.cos(0.5 * angle)
        s = ti.sin(0.5 * angle) / angle
    return vec4(c, rv[0] * s, rv[1] * s, rv[2] * s)


@ti.func
def closest_point_on_triangle(p: vec3, a: vec3, b: vec3, c: vec3):
    """Closest point to p on triangle abc and which feature it lies on.

    Returns (point, region) with region REGION_FACE, REGION_EDGE0 + k (k = 0: ab, 1: bc, 2: ca) or
    REGION_VERTEX0 + k (k = 0: a, 1: b, 2: c). Points exactly on an edge are given to the edge.
    Voronoi-region walk as in Ericson, Real-Time Collision Detection, sec. 5.1.5.
    """
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = ab.dot(ap)
    d2 = ac.dot(ap)
    bp = p - b
    d3 = ab.dot(bp)
    d4 = ac.dot(bp)
    cp = p - c
    d5 = ab.dot(cp)
    d6 = ac.dot(cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    q = a
    region = REGION_VERTEX0
    if d1 <= 0 and d2 <= 0:
        q = a
        region = REGION_VERTEX0
    elif d3 >= 0 and d4 <= d3:
        q = b
        region = REGION_VERTEX0 + 1
    elif vc <= 0 and d1 >= 0 and d3 <= 0:
        q = a + ab * (d1 / (d1 - d3))
        region = REGION_EDGE0
    elif d6 >= 0 and d5 <= d6:
        q = c
        region = REGION_VERTEX0 + 2
    elif vb <= 0 and d2 >= 0 and d6 <= 0:
        q = a + ac * (d2 / (d2 - d6))
        region = REGION_EDGE0 + 2
    elif va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        q = b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))
        region = REGION_EDGE0 + 1
    else:
        denom = 1.0 / (va + vb + vc)
        q = a + ab * (vb * denom) + ac * (vc * denom)
        region = REGION_FACE
    return q, region
