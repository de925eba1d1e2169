"""Triangle meshes for the 3-D view: unit primitives, meshes read by pinocchio, and their decimation.

A mesh is a pair ``(vertices, triangles)``: a float array of shape (n, 3) and an int array of
shape (m, 3). Normals are not stored: the viewer shades each triangle flat from its own plane,
which is what a decimated mesh looks best with.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Mesh", "unit_cylinder", "unit_sphere", "unit_box", "decimate", "fcl_mesh"]

Mesh = tuple[np.ndarray, np.ndarray]

#: Triangles a decimated mesh keeps at most (the UR5's seven visual meshes then weigh ~0.5 MB).
MAX_TRIANGLES = 3000


def unit_cylinder(segments: int = 28) -> Mesh:
    """A closed cylinder of radius 1 from z = −1 to z = 1.

    Examples
    --------
    >>> v, f = unit_cylinder(8)
    >>> v.shape, f.shape, float(abs(v[:, 2]).max())
    ((18, 3), (32, 3), 1.0)
    """
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.column_stack((np.cos(a), np.sin(a)))
    v = np.vstack((np.column_stack((ring, -np.ones(segments))), np.column_stack((ring, np.ones(segments))),
                   [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]))
    k = np.arange(segments)
    n = (k + 1) % segments
    bottom, top = 2 * segments, 2 * segments + 1
    faces = np.vstack((np.column_stack((k, n, segments + n)), np.column_stack((k, segments + n, segments + k)),
                       np.column_stack((np.full(segments, bottom), n, k)),
                       np.column_stack((np.full(segments, top), segments + k, segments + n))))
    return v, faces


def unit_sphere(rings: int = 12, segments: int = 24) -> Mesh:
    """A UV sphere of radius 1.

    Examples
    --------
    >>> v, f = unit_sphere()
    >>> bool(np.allclose(np.linalg.norm(v, axis=1), 1.0))
    True
    """
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    v = np.column_stack((np.sin(th).ravel() * np.cos(ph).ravel(), np.sin(th).ravel() * np.sin(ph).ravel(),
                         np.cos(th).ravel()))
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (i * segments + j).ravel()
    b = (i * segments + (j + 1) % segments).ravel()
    c, d = a + segments, b + segments
    return v, np.vstack((np.column_stack((a, c, b)), np.column_stack((b, c, d))))


def unit_box() -> Mesh:
    """The cube [−1, 1]³.

    Examples
    --------
    >>> unit_box()[1].shape
    (12, 3)
    """
    v = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return v, np.array(faces)


def decimate(mesh: Mesh, max_triangles: int = MAX_TRIANGLES) -> Mesh:
    """Fewer triangles by vertex clustering, until at most ``max_triangles`` remain.

    Vertices are snapped to a grid whose cell grows by 1.25× until the budget holds; the
    vertices of a cell merge into their mean, and triangles that collapse are dropped. Shapes
    keep their outline to about one cell (the budget of 3000 keeps a UR5 link's silhouette
    to a few millimetres).

    Parameters
    ----------
    mesh : (vertices, triangles)
    max_triangles : int

    Examples
    --------
    >>> v, f = decimate(unit_sphere(60, 120), 500)
    >>> len(f) <= 500, bool(np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=0.1))
    (True, True)
    """
    v, f = np.asarray(mesh[0], dtype=float), np.asarray(mesh[1], dtype=np.int64)
    if len(f) <= max_triangles:
        return v, f
    size = float(np.linalg.norm(np.ptp(v, axis=0)))
    cell = size / 400.0
    while True:
        keys = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
        _, label, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        label = label.ravel()
        g = label[f]
        keep = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 0] != g[:, 2])
        g = np.unique(np.sort(g[keep], axis=1), axis=0, return_index=True)[1]
        faces = label[f][keep][np.sort(g)]
        if len(faces) <= max_triangles:
            sums = np.zeros((len(counts), 3))
            np.add.at(sums, label, v)
            return sums / counts[:, None], faces
        cell *= 1.25


def fcl_mesh(geometry: Any) -> Mesh | None:
    """The triangles of an hpp-fcl ``BVHModel`` (a mesh pinocchio read from a URDF), else None.

    Parameters
    ----------
    geometry : hppfcl.CollisionGeometry
    """
    if not hasattr(geometry, "tri_indices") or not hasattr(geometry, "vertices"):
        return None
    v = np.array(geometry.vertices(), dtype=float)
    tris = [geometry.tri_indices(i) for i in range(int(geometry.num_tris))]
    f = np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.int64).reshape(-1, 3)
    return v, f
