"""Surface sampling of a :class:`~distinct.data.synthetic.primitives.PartMesh` and the
frames (:data:`FRAMES`) the sampled points are normalised in."""

from __future__ import annotations

import numpy as np

from .primitives import PartMesh

__all__ = ["FRAMES", "sample_part_points", "shared_part_frame"]


def sample_part_points(part_mesh: PartMesh, num_points: int,
                       rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Uniform area-weighted surface samples, deterministic given ``rng``.

    Faces are chosen with ``rng.choice`` with probability proportional to their area, and a
    point is placed with uniform barycentric coordinates (folded square) inside its face.

    Returns:
        points (P, 3) float32 and the index of each point's face (P,) int64.
    """
    mesh = part_mesh.mesh
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    total = area.sum()
    if not np.isfinite(total) or total <= 0:
        raise ValueError("cannot sample a mesh with zero or non-finite surface area")
    face = rng.choice(len(area), size=int(num_points), p=area / total).astype(np.int64)
    uv = rng.random((int(num_points), 2))
    flip = uv.sum(axis=1) > 1.0
    uv[flip] = 1.0 - uv[flip]
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)[face]]
    pts = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    return pts.astype(np.float32), face


FRAMES: tuple[str, ...] = ("shared", "unit_sphere")
"""How :func:`make_synthetic_set` normalises a shape.

``shared``: centre on the area-weighted centroid of the shape's *non-distinctive* faces and
divide by their largest vertex distance from it. The frame is a function of the shared parts
only, so two types built from identically seeded generators land in the identical frame and
the shared parts keep the same distribution in every type, as the exact ground truth
requires. The distinctive parts may reach past radius 1 (a T-tail to ~1.35).
``unit_sphere``: centre on the mean of the sampled points, farthest point at norm 1 (the
ModelNet convention). On an intra-class pair this leaks the type into *every* part: the rear
engines and T-tail of a tail-engine plane move its centroid aft and shrink it by ~8 %, so a
logistic regression on the normalised fuselage points alone tells four- from tail-engine
planes apart 95 % of the time (0.54 with ``shared``).
"""


def shared_part_frame(part_mesh: PartMesh) -> tuple[np.ndarray, float]:
    """``(centre, scale)`` of the ``shared`` frame: the shape's non-distinctive faces only.

    Falls back to every face when the whole shape is distinctive.
    """
    mesh = part_mesh.mesh
    keep = ~part_mesh.distinctive_face_mask
    if not keep.any():
        keep = np.ones(len(mesh.faces), dtype=bool)
    area = np.asarray(mesh.area_faces, dtype=np.float64)[keep]
    centroids = np.asarray(mesh.triangles_center, dtype=np.float64)[keep]
    centre = (centroids * area[:, None]).sum(axis=0) / max(float(area.sum()), 1e-300)
    verts = np.asarray(mesh.vertices, dtype=np.float64)[np.unique(np.asarray(mesh.faces)[keep])]
    scale = float(np.linalg.norm(verts - centre, axis=1).max())
    return centre, (scale if scale > 0 else 1.0)
