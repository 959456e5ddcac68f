"""Scenes for the view-selection app: a small synthetic room, or a user's scene mesh.

:func:`build_synthetic_scene` places shapes (procedural ones from
:mod:`distinct.data.synthetic`, named ``family/class``, or mesh files such as ModelNet's) on a
grid on a floor slab, in metres, z up. Every face remembers its object and whether it belongs
to a ground-truth distinctive part (procedural shapes only), so view selection can be scored.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh

from distinct.data.sources import resolve_path
from distinct.data.synthetic import FAMILIES

DEFAULT_OBJECTS = ("synthetic_mix/chair", "synthetic_mix/table", "synthetic_mix/lamp",
                   "airplanes/four_engine", "synthetic_mix/mug", "airplanes/tail_engine")


@dataclass
class Scene:
    """A triangle mesh with per-face object ids (-1 = floor / unknown)."""

    mesh: trimesh.Trimesh
    face_objects: np.ndarray
    object_names: list[str] = field(default_factory=list)
    face_distinctive: np.ndarray | None = None  # (F,) bool ground truth, when known

    @property
    def centre(self) -> np.ndarray:
        return self.mesh.bounds.mean(axis=0)


def _object_mesh(spec: str, rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """(mesh, distinctive-face mask) of ``family/class`` or of a mesh file."""
    family, _, cls = spec.partition("/")
    if family in FAMILIES and cls in FAMILIES[family].class_names:
        part_mesh = FAMILIES[family].build(cls, rng)
        return part_mesh.mesh.copy(), part_mesh.distinctive_face_mask
    path = resolve_path(spec)
    if not path.is_file():
        known = [f"{f}/{c}" for f, s in FAMILIES.items() for c in s.class_names]
        raise ValueError(f"views.synthetic.objects: {spec!r} is neither a mesh file nor one of "
                         f"{known}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = trimesh.load(path, force="mesh", process=False)
    return mesh, np.zeros(len(mesh.faces), dtype=bool)


def _standing(mesh: trimesh.Trimesh, size: float, xy: np.ndarray, yaw: float) -> trimesh.Trimesh:
    """Scale the longest side to ``size``, turn by ``yaw`` about z, stand on z = 0 at ``xy``."""
    mesh = mesh.copy()
    lo, hi = mesh.bounds
    mesh.apply_translation(-np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))
    mesh.apply_scale(size / max(float((hi - lo).max()), 1e-9))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(yaw, [0, 0, 1]))
    mesh.apply_translation([xy[0], xy[1], -mesh.bounds[0, 2]])
    return mesh


def build_synthetic_scene(objects: Sequence[str] = DEFAULT_OBJECTS, spacing: float = 1.5,
                          object_size: float = 0.8, margin: float = 0.75,
                          floor_thickness: float = 0.05, seed: int = 0) -> Scene:
    """Objects on a grid ``spacing`` metres apart on a floor slab whose top is z = 0.

    Args:
        objects: ``family/class`` of :data:`distinct.data.synthetic.FAMILIES` or mesh paths.
        spacing: grid step between object centres (m).
        object_size: longest side of every object after scaling (m).
        margin: floor beyond the outermost objects (m).
        floor_thickness: slab thickness (m).
        seed: geometry and yaw of the procedural objects.
    """
    if not objects:
        raise ValueError("views.synthetic.objects is empty")
    rng = np.random.default_rng(seed)
    cols = math.ceil(math.sqrt(len(objects)))
    rows = math.ceil(len(objects) / cols)
    meshes, ids, distinctive = [], [], []
    for k, spec in enumerate(objects):
        mesh, mask = _object_mesh(str(spec), rng)
        xy = np.array([(k % cols - (cols - 1) / 2) * spacing, (k // cols - (rows - 1) / 2) * spacing])
        meshes.append(_standing(mesh, object_size, xy, float(rng.uniform(0, 2 * np.pi))))
        ids.append(np.full(len(mesh.faces), k))
        distinctive.append(mask)
    width = (cols - 1) * spacing + object_size + 2 * margin
    depth = (rows - 1) * spacing + object_size + 2 * margin
    floor = trimesh.creation.box(extents=[width, depth, floor_thickness])
    floor.apply_translation([0, 0, -floor_thickness / 2])
    meshes.append(floor)
    ids.append(np.full(len(floor.faces), -1))
    distinctive.append(np.zeros(len(floor.faces), dtype=bool))
    mesh = trimesh.util.concatenate(meshes)
    return Scene(mesh, np.concatenate(ids), [str(o) for o in objects], np.concatenate(distinctive))


def load_scene(path: str) -> Scene:
    """A user's scene mesh (all faces of unknown object)."""
    file = resolve_path(path)
    if not file.is_file():
        raise FileNotFoundError(f"views.mesh: scene file not found: {file}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh = trimesh.load(file, force="mesh", process=False)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or not mesh.area > 0:
        raise ValueError(f"views.mesh: {file} is not a triangle mesh with surface area")
    return Scene(mesh, np.full(len(mesh.faces), -1))
