#!/usr/bin/python3
"""Coverage of metro's scan conversion: how far a surface point is from the nearest sample.

    coverage.py RUN.h5 SIDE MESH [POINTS]

Draws POINTS (default 200000) points uniformly over the surface of MESH (the side's pivot,
fan-triangulated as metro does: Open3D reads PLY polygons the same way), finds each one's
nearest sample of SIDE in the run file (Open3D's exact k-NN search) and prints, in units
of the lattice spacing h, the quantiles of that distance and the share of points within
h/sqrt(2) (the bound of docs/algorithms.md), for all points and separately for the points
on faces smaller than h^2 (where the bound is not promised). Tab-separated, one line per
group: group, points, share within h/sqrt2, median, p99, p99.9, max.
"""
import sys

import h5py
import numpy as np
import open3d as o3d


def main():
    run, side, mesh_path = sys.argv[1], sys.argv[2], sys.argv[3]
    n = int(float(sys.argv[4])) if len(sys.argv) > 4 else 200000
    with h5py.File(run, "r") as f:
        samples = f[side + "/samples/position"][:].astype(np.float64)
        h = float(f[side].attrs["lattice_spacing"])
    mesh = o3d.io.read_triangle_mesh(mesh_path)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    t = np.asarray(mesh.triangles)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(1)
    face = rng.choice(len(t), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    pts = (1 - s)[:, None] * a[face] + (s * (1 - r2))[:, None] * b[face] + (s * r2)[:, None] * c[face]
    nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(samples))
    nns.knn_index()
    _, d2 = nns.knn_search(o3d.core.Tensor(pts), 1)
    d = np.sqrt(d2.numpy()[:, 0]) / h
    small = area[face] < h * h
    print(f"# {mesh_path} {side}: h = {h:.6g}, {len(samples)} samples, {len(t)} faces, "
          f"{np.mean(area < h * h) * 100:.1f}% of faces (carrying {area[area < h * h].sum() / area.sum() * 100:.1f}% "
          f"of the area) smaller than h^2")
    for name, sel in (("all", np.ones(n, bool)), ("faces >= h^2", ~small), ("faces < h^2", small)):
        x = d[sel]
        if len(x) == 0:
            print(f"{name}\t0\t-\t-\t-\t-\t-")
            continue
        q = np.quantile(x, [0.5, 0.99, 0.999])
        print(f"{name}\t{len(x)}\t{np.mean(x <= 2 ** -0.5) * 100:.2f}%\t{q[0]:.3f}\t{q[1]:.3f}\t{q[2]:.3f}\t{x.max():.3f}")


if __name__ == "__main__":
    main()
