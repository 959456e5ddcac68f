"""Mesh primitives of the synthetic shapes: the part-labelled :class:`PartMesh` and the
lofted tubes, deformed boxes, cylinders and swept tubes (numpy / :mod:`trimesh.creation`) the
builders concatenate into one."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

__all__ = [
    "PartMesh",
    "Piece",
    "assemble",
    "box",
    "cylinder",
    "hexa",
    "loft",
    "mirror_y",
    "rotate_y",
    "sweep",
]


@dataclass
class PartMesh:
    """One procedural shape with a part label per face.

    Attributes:
        mesh: the concatenated mesh (built with ``process=False`` so faces keep their order).
        face_parts: (F,) int64 part id per face, an index into ``part_names``.
        part_names: the part list this shape's ids index into (may name absent parts).
        distinctive_parts: names of the parts that are ground-truth distinctive for this shape
            within its pair / family.
        shape_type: the type of the shape, e.g. ``"four_engine"``.
    """

    mesh: trimesh.Trimesh
    face_parts: np.ndarray
    part_names: list[str]
    distinctive_parts: list[str]
    shape_type: str

    def part_mask(self, names: Sequence[str]) -> np.ndarray:
        """(F,) bool: faces whose part is one of ``names``."""
        ids = [self.part_names.index(n) for n in names if n in self.part_names]
        return np.isin(self.face_parts, np.asarray(ids, dtype=np.int64))

    @property
    def distinctive_face_mask(self) -> np.ndarray:
        """(F,) bool: faces of the distinctive parts."""
        return self.part_mask(self.distinctive_parts)


Piece = tuple[np.ndarray, np.ndarray, str]  # vertices, faces, part name


def loft(
    centers: np.ndarray,
    radii: np.ndarray,
    sections: int,
    axis: str = "x",
    cap_start: bool = True,
    cap_end: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Tube through rings of (elliptic) cross-section perpendicular to ``axis`` ("x" or "z").

    ``radii`` is (N,) or (N, 2); a zero radius at either end becomes a single tip vertex.
    Returns (vertices, faces), faces oriented outward when the rings advance along +axis.
    """
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if radii.ndim == 1:
        radii = np.stack([radii, radii], axis=1)
    theta = 2.0 * np.pi * np.arange(sections) / sections
    cos, sin = np.cos(theta), np.sin(theta)
    n = len(centers)
    tip0 = bool(np.all(radii[0] == 0))
    tip1 = bool(np.all(radii[-1] == 0))
    verts: list[np.ndarray] = []
    starts: list[int] = []
    count = 0
    for i in range(n):
        starts.append(count)
        if (i == 0 and tip0) or (i == n - 1 and tip1):
            verts.append(centers[i][None])
            count += 1
            continue
        ring = np.zeros((sections, 3))
        a, b = radii[i]
        if axis == "x":
            ring[:, 1], ring[:, 2] = a * cos, b * sin
        else:
            ring[:, 0], ring[:, 1] = a * cos, b * sin
        verts.append(centers[i] + ring)
        count += sections
    k = np.arange(sections)
    k1 = (k + 1) % sections
    faces: list[np.ndarray] = []
    for i in range(n - 1):
        s0, s1 = starts[i], starts[i + 1]
        if i == 0 and tip0:
            faces.append(np.stack([np.full(sections, s0), s1 + k1, s1 + k], axis=1))
        elif i + 1 == n - 1 and tip1:
            faces.append(np.stack([s0 + k, s0 + k1, np.full(sections, s1)], axis=1))
        else:
            faces.append(np.stack([s0 + k, s0 + k1, s1 + k1], axis=1))
            faces.append(np.stack([s0 + k, s1 + k1, s1 + k], axis=1))
    if cap_start and not tip0:
        c = count
        verts.append(centers[0][None])
        count += 1
        faces.append(np.stack([np.full(sections, c), starts[0] + k1, starts[0] + k], axis=1))
    if cap_end and not tip1:
        c = count
        verts.append(centers[-1][None])
        count += 1
        s = starts[-1]
        faces.append(np.stack([np.full(sections, c), s + k, s + k1], axis=1))
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64)


_BOX = trimesh.creation.box(bounds=[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
_BOX_IDX = np.rint(_BOX.vertices).astype(np.int64)  # (8, 3) corner indices a, b, c in {0, 1}
_BOX_FACES = np.asarray(_BOX.faces, dtype=np.int64)


def hexa(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A deformed box (12 triangles) from ``corners[a, b, c]`` (2, 2, 2, 3).

    The index axes (a, b, c) must map roughly onto (+x, +y, +z) to keep faces outward.
    """
    corners = np.asarray(corners, dtype=np.float64)
    verts = corners[_BOX_IDX[:, 0], _BOX_IDX[:, 1], _BOX_IDX[:, 2]]
    return verts, _BOX_FACES.copy()


def box(lo: Sequence[float], hi: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box between corners ``lo`` and ``hi``."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return _BOX_IDX * (hi_a - lo_a) + lo_a, _BOX_FACES.copy()


def cylinder(p0: Sequence[float], p1: Sequence[float], radius: float,
              sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder between two points (:func:`trimesh.creation.cylinder`)."""
    m = trimesh.creation.cylinder(radius=radius, segment=[p0, p1], sections=sections)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def mirror_y(piece: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Mirror through the x-z plane, flipping the winding to keep faces outward."""
    v, f = piece
    return v * np.array([1.0, -1.0, 1.0]), f[:, ::-1].copy()


def rotate_y(piece: tuple[np.ndarray, np.ndarray], angle: float,
              pivot: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Rotate about an axis parallel to y through ``pivot`` (positive tilts +z toward +x)."""
    v, f = piece
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    p = np.asarray(pivot, dtype=np.float64)
    return (v - p) @ rot.T + p, f


def sweep(path: np.ndarray, radius: float, sections: int,
           ref: Sequence[float] = (0.0, 1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Open tube of constant radius along a polyline; ``ref`` must not be tangent to it."""
    path = np.asarray(path, dtype=np.float64)
    tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    r = np.asarray(ref, dtype=np.float64)
    n1 = r - (tang @ r)[:, None] * tang
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(tang, n1)
    theta = 2.0 * np.pi * np.arange(sections) / sections
    rings = path[:, None, :] + radius * (
        np.cos(theta)[None, :, None] * n1[:, None, :] + np.sin(theta)[None, :, None] * n2[:, None, :]
    )
    k = np.arange(sections)
    k1 = (k + 1) % sections
    faces = []
    for i in range(len(path) - 1):
        s0, s1 = i * sections, (i + 1) * sections
        faces.append(np.stack([s0 + k, s1 + k1, s0 + k1], axis=1))
        faces.append(np.stack([s0 + k, s1 + k, s1 + k1], axis=1))
    return rings.reshape(-1, 3), np.concatenate(faces).astype(np.int64)


def assemble(pieces: list[Piece], part_names: list[str], distinctive: list[str],
              shape_type: str) -> PartMesh:
    """Concatenate pieces into one mesh with a per-face part id."""
    verts, faces, parts = [], [], []
    offset = 0
    for v, f, name in pieces:
        verts.append(v)
        faces.append(f + offset)
        parts.append(np.full(len(f), part_names.index(name), dtype=np.int64))
        offset += len(v)
    mesh = trimesh.Trimesh(vertices=np.concatenate(verts), faces=np.concatenate(faces),
                           process=False)
    return PartMesh(mesh=mesh, face_parts=np.concatenate(parts), part_names=list(part_names),
                    distinctive_parts=list(distinctive), shape_type=shape_type)
