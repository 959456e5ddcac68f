"""The synthetic families (:data:`FAMILIES`) and their sampled sets (:func:`make_synthetic_set`,
:func:`write_mesh_folder`)."""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from distinct.data.unit_sphere import normalize_unit_sphere

from .airplanes import AIRPLANE_PARTS, make_airplane
from .frames import FRAMES, sample_part_points, shared_part_frame
from .furniture import MIX_CLASS_PARTS, make_chair, make_lamp, make_mug, make_table
from .primitives import PartMesh

__all__ = ["FAMILIES", "FamilySpec", "SyntheticSet", "make_synthetic_set", "write_mesh_folder"]


@dataclass
class SyntheticSet:
    """A sampled synthetic family.

    Attributes:
        points: (S, P, 3) float32, each shape normalised in its family's frame
            (:data:`FRAMES`).
        gt_mask: (S, P) bool, True on ground-truth distinctive points.
        part_ids: (S, P) int64 per-point part id, an index into ``part_names``.
        part_names: the family-wide part list.
        labels: (S,) int64 type index into ``class_names``.
        class_names: the family's types.
        names: S unique names, e.g. ``"four_engine_0003"``.
        meshes: the :class:`PartMesh` of every shape (un-normalised coordinates, each with its
            own ``part_names``) when requested with ``keep_meshes=True``, else ``None``.
        family: the family name.
    """

    points: np.ndarray
    gt_mask: np.ndarray
    part_ids: np.ndarray
    part_names: list[str]
    labels: np.ndarray
    class_names: list[str]
    names: list[str]
    meshes: list[PartMesh] | None = None
    family: str = ""

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class FamilySpec:
    """A synthetic family: its types, its part list and how to build one shape of a type.

    Attributes:
        name: family name (key of :data:`FAMILIES`).
        class_names: the types, in label order.
        part_names: the family-wide part list ``SyntheticSet.part_ids`` index into.
        build: ``build(class_name, rng) -> PartMesh`` with the family's ground truth set.
        description: one line on what is distinctive.
        frame: default normalisation of the sampled points (see :data:`FRAMES`).
    """

    name: str
    class_names: tuple[str, ...]
    part_names: tuple[str, ...]
    build: Callable[[str, np.random.Generator], PartMesh]
    description: str
    frame: str = "shared"


_WING_ENGINES = ["inner_wing_engine", "outer_wing_engine"]


def _build_airplanes(cls: str, rng: np.random.Generator) -> PartMesh:
    if cls == "four_engine":
        return make_airplane("four_engine", rng, tail="low",
                             distinctive_parts=[*_WING_ENGINES, "horizontal_tail"])
    return make_airplane("tail_engine", rng, tail="t",
                         distinctive_parts=["rear_engine", "horizontal_tail"])


def _build_airplanes_two(cls: str, rng: np.random.Generator) -> PartMesh:
    if cls == "four_engine":
        return make_airplane("four_engine", rng, tail="low",
                             distinctive_parts=["outer_wing_engine"])
    return make_airplane("two_engine", rng, tail="low", distinctive_parts=[])


def _build_tails(cls: str, rng: np.random.Generator) -> PartMesh:
    pm = make_airplane("two_engine", rng, tail="low" if cls == "low_tail" else "t",
                       distinctive_parts=["horizontal_tail"])
    pm.shape_type = cls
    return pm


def _build_mix(cls: str, rng: np.random.Generator) -> PartMesh:
    coin = bool(rng.random() < 0.5)  # within-class base variation, drawn for every class
    if cls == "chair":
        return make_chair(rng, base="legs" if coin else "swivel")
    if cls == "table":
        return make_table(rng, base="legs" if coin else "pedestal")
    if cls == "lamp":
        return make_lamp(rng)
    return make_mug(rng)


def _union(*lists: list[str]) -> tuple[str, ...]:
    out: list[str] = []
    for lst in lists:
        out += [p for p in lst if p not in out]
    return tuple(out)


FAMILIES: dict[str, FamilySpec] = {
    "airplanes": FamilySpec(
        "airplanes", ("four_engine", "tail_engine"), tuple(AIRPLANE_PARTS), _build_airplanes,
        "four wing engines + low tail vs rear engines + T-tail; mask = engines + horizontal tail",
    ),
    "airplanes_two": FamilySpec(
        "airplanes_two", ("four_engine", "two_engine"), tuple(AIRPLANE_PARTS),
        _build_airplanes_two,
        "four vs two wing engines (inner pair shared); mask = outer engines of four-engine planes",
    ),
    "tails": FamilySpec(
        "tails", ("low_tail", "t_tail"), tuple(AIRPLANE_PARTS), _build_tails,
        "low tail vs T-tail, same two wing engines; mask = horizontal stabiliser on both",
    ),
    "synthetic_mix": FamilySpec(
        "synthetic_mix", ("chair", "table", "lamp", "mug"),
        _union(*MIX_CLASS_PARTS.values()), _build_mix,
        "chair/table/lamp/mug; mask = class-specific parts (backrest+armrest, none, "
        "shade+bulb, handle)",
        # different classes share no geometry by construction, so there is no common part
        # to anchor a frame on: each shape fills the unit sphere
        frame="unit_sphere",
    ),
}
"""The synthetic families by name (see :mod:`distinct.data.synthetic` for the ground truth)."""


def _family(family: str | FamilySpec) -> FamilySpec:
    if isinstance(family, FamilySpec):
        return family
    if family not in FAMILIES:
        raise ValueError(f"unknown synthetic family {family!r}; valid families: {sorted(FAMILIES)}")
    return FAMILIES[family]


def _class_order(num_shapes: int, num_classes: int,
                 proportions: Sequence[float] | None) -> np.ndarray:
    """Deterministic interleaved labels with counts by largest-remainder rounding."""
    if proportions is None:
        p = np.full(num_classes, 1.0 / num_classes)
    else:
        p = np.asarray(list(proportions), dtype=np.float64)
        if p.shape != (num_classes,):
            raise ValueError(f"proportions must have {num_classes} entries, got {len(p)}")
        if np.any(p < 0) or not np.isfinite(p).all() or p.sum() <= 0:
            raise ValueError(f"proportions must be non-negative with a positive sum, got {p}")
        p = p / p.sum()
    raw = p * num_shapes
    counts = np.floor(raw).astype(np.int64)
    rest = num_shapes - counts.sum()
    order = np.argsort(-(raw - counts), kind="stable")
    counts[order[:rest]] += 1
    keys = [((k + 0.5) / n, c) for c, n in enumerate(counts) for k in range(n)]
    return np.array([c for _, c in sorted(keys)], dtype=np.int64)


def _iter_shapes(spec: FamilySpec, num_shapes: int, seed: int,
                 proportions: Sequence[float] | None,
                 ) -> Iterator[tuple[int, str, PartMesh, np.random.Generator]]:
    """Yield (label, name, part_mesh, sampling rng) for every shape of a family."""
    if num_shapes < 1:
        raise ValueError(f"num_shapes must be >= 1, got {num_shapes}")
    labels = _class_order(int(num_shapes), len(spec.class_names), proportions)
    root = np.random.SeedSequence([int(seed), zlib.crc32(spec.name.encode())])
    counters = [0] * len(spec.class_names)
    for label, child in zip(labels, root.spawn(len(labels)), strict=True):
        geo, samp = (np.random.default_rng(s) for s in child.spawn(2))
        cls = spec.class_names[label]
        name = f"{cls}_{counters[label]:04d}"
        counters[label] += 1
        yield int(label), name, spec.build(cls, geo), samp


def make_synthetic_set(
    family: str | FamilySpec,
    num_shapes: int,
    num_points: int = 2048,
    seed: int = 0,
    proportions: Sequence[float] | None = None,
    keep_meshes: bool = False,
    frame: str | None = None,
) -> SyntheticSet:
    """Build and sample a synthetic family.

    Types are interleaved deterministically (e.g. A, B, A, B, ...); the number of shapes per
    type follows ``proportions`` (default equal) by largest-remainder rounding. Each shape has
    its own generator spawned from ``(seed, family)``, so different seeds give different shapes.

    Args:
        family: a key of :data:`FAMILIES`, or a :class:`FamilySpec` (e.g. a folder of
            :data:`~distinct.data.synthetic.benchmark.TYPE_BENCHMARK`).
        num_shapes: total number of shapes.
        num_points: points sampled per shape (uniform by area).
        seed: non-negative integer seed.
        proportions: relative share of each type, in ``class_names`` order.
        keep_meshes: also return the :class:`PartMesh` of every shape.
        frame: normalisation, one of :data:`FRAMES`; ``None`` takes the family's default
            (``shared`` for the airplane pairs, ``unit_sphere`` for ``synthetic_mix``).

    Raises:
        ValueError: unknown family or frame (the message names it and the valid ones), bad
            sizes or bad proportions.
    """
    spec = _family(family)
    frame = spec.frame if frame is None else str(frame)
    if frame not in FRAMES:
        raise ValueError(f"unknown synthetic frame {frame!r}; valid frames: {list(FRAMES)}")
    if num_points < 1:
        raise ValueError(f"num_points must be >= 1, got {num_points}")
    fam_parts = list(spec.part_names)
    pts, masks, pids, labels, names, meshes = [], [], [], [], [], []
    for label, name, pm, samp in _iter_shapes(spec, num_shapes, seed, proportions):
        p, face = sample_part_points(pm, num_points, samp)
        local = pm.face_parts[face]
        lut = np.array([fam_parts.index(n) for n in pm.part_names], dtype=np.int64)
        dist_ids = [pm.part_names.index(n) for n in pm.distinctive_parts]
        if frame == "shared":
            centre, scale = shared_part_frame(pm)
            pts.append(((p - centre) / scale).astype(np.float32))
        else:
            pts.append(normalize_unit_sphere(p))
        masks.append(np.isin(local, dist_ids))
        pids.append(lut[local])
        labels.append(label)
        names.append(name)
        if keep_meshes:
            meshes.append(pm)
    return SyntheticSet(
        points=np.stack(pts).astype(np.float32),
        gt_mask=np.stack(masks).astype(bool),
        part_ids=np.stack(pids).astype(np.int64),
        part_names=fam_parts,
        labels=np.asarray(labels, dtype=np.int64),
        class_names=list(spec.class_names),
        names=names,
        meshes=meshes if keep_meshes else None,
        family=spec.name,
    )


def write_mesh_folder(
    family: str | FamilySpec,
    root: str | Path,
    num_shapes: int,
    seed: int = 0,
    file_type: str = "ply",
    proportions: Sequence[float] | None = None,
) -> list[Path]:
    """Write the family's meshes as ``root/<class_name>/<name>.<file_type>``.

    The shapes are the same as those of :func:`make_synthetic_set` with the same arguments
    (un-normalised coordinates, no part labels in the files).

    Returns:
        The written paths, in shape order.
    """
    spec = _family(family)
    ext = file_type.lower().lstrip(".")
    root = Path(root)
    out: list[Path] = []
    for label, name, pm, _ in _iter_shapes(spec, num_shapes, seed, proportions):
        folder = root / spec.class_names[label]
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.{ext}"
        pm.mesh.export(path, file_type=ext)
        out.append(path)
    return out
