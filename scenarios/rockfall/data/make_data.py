"""Regenerate the data files of the shipped rockfall scenarios (seeded, so the output is stable):

    python scenarios/rockfall/data/make_data.py

- highwall_24m.obj: the 24 m highwall of scenarios/highwall_rockfall.yaml as a mesh file, its
  facets in OBJ objects named crest, face, bench and toe (full float precision);
- rock.obj: a closed, convex rock of about 0.5 x 0.35 x 0.25 m half-axes (hull of seeded points);
- gully.asc: a 1 m ESRI ASCII grid of a 30 m high, rough slope with a gully (scanned-style);
- bench.xyz: a 0.5 m XYZ point grid of a face, a bench and toe ground, in shuffled order.
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def write_obj(path, vertices, triangles, parts):
    lines = ["# written by make_data.py"]
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    for name in dict.fromkeys(parts):
        lines.append(f"o {name}")
        lines += [f"f {a + 1} {b + 1} {c + 1}" for (a, b, c), p in zip(triangles, parts) if p == name]
    path.write_text("\n".join(lines) + "\n")


def highwall_obj():
    import sys

    sys.path.insert(0, str(HERE.parents[2]))
    from dsl.geometry.slopes import highwall
    from dsl.geometry.terrain import highwall_parts

    args = dict(height=24.0, face_angle_deg=72, crest_length=5.0, toe_length=15.0,
                benches=[{"at": 12.0, "width": 3.0}])
    v, t = highwall(width=20.0, facet_size=2.0, **args)
    parts = highwall_parts(args["height"], args["face_angle_deg"], args["crest_length"],
                           args["toe_length"], args["benches"], v, t)
    write_obj(HERE / "highwall_24m.obj", v, t, list(parts))


def rock_obj():
    import trimesh

    rng = np.random.default_rng(7)
    p = rng.normal(size=(48, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p *= np.array([0.5, 0.35, 0.25]) * rng.uniform(0.85, 1.0, size=(48, 1))
    hull = trimesh.convex.convex_hull(p)
    write_obj(HERE / "rock.obj", hull.vertices, hull.faces, ["rock"] * len(hull.faces))


def gully_asc():
    rng = np.random.default_rng(11)
    nx, ny, cs = 41, 25, 1.0
    x = np.arange(nx) * cs
    y = np.arange(ny) * cs - 12.0
    X, Y = np.meshgrid(x, y)
    z = 30.0 * np.clip(1.0 - X / 30.0, 0.0, 1.0) ** 1.4          # concave slope, flat toe from x = 30
    z += 1.5 * np.exp(-(Y / 3.0) ** 2) * np.clip(X / 30.0, 0, 1) * -1.0   # a gully down the middle
    z += 0.15 * rng.standard_normal(z.shape)                       # scanner-like roughness
    rows = [" ".join(f"{v:.3f}" for v in row) for row in z[::-1]]  # north (largest y) first
    header = [f"ncols {nx}", f"nrows {ny}", "xllcenter 0.0", "yllcenter -12.0",
              f"cellsize {cs}", "NODATA_value -9999"]
    (HERE / "gully.asc").write_text("\n".join(header + rows) + "\n")


def bench_xyz():
    rng = np.random.default_rng(5)
    x = np.arange(0.0, 16.01, 0.5)
    y = np.arange(-3.0, 3.01, 0.5)
    X, Y = np.meshgrid(x, y)
    z = np.where(X < 4, 8.0 - 1.5 * X, np.where(X < 6, 2.0, np.maximum(0.0, 2.0 - (X - 6) * 1.0)))
    pts = np.column_stack([X.ravel(), Y.ravel(), z.ravel()])
    pts = pts[rng.permutation(len(pts))]
    (HERE / "bench.xyz").write_text("# x y z [m]\n" + "\n".join(f"{a:.3f} {b:.3f} {c:.3f}"
                                                              for a, b, c in pts) + "\n")


if __name__ == "__main__":
    highwall_obj()
    rock_obj()
    gully_asc()
    bench_xyz()
