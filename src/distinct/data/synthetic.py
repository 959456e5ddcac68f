"""Procedural, part-labelled synthetic shapes with exact distinctive-region ground truth.

Every shape is a concatenation of simple primitives (lofted tubes, deformed boxes, cylinders,
icospheres built with :mod:`trimesh.creation` or small numpy helpers) with a part id per face.
Shapes are generated deterministically from a :class:`numpy.random.Generator`; nothing is
shipped as a file. Convention: z up, the fuselage / main axis along x.

Exact ground truth
------------------
Within a family the types differ *only* in their distinctive parts. Every builder draws *all*
of its random parameters unconditionally and in a fixed order (including the parameters of
parts the requested variant does not build), so the shared parts of two types built from
identically seeded generators are bit-identical, and therefore the shared parts follow the
same distribution in every type. The variant only decides which parts are assembled.
:func:`make_synthetic_set` keeps it that way after normalisation: the airplane pairs are put
in a frame computed from the shared parts alone (:data:`FRAMES`, ``shared``), because the
per-shape unit sphere would move and shrink the shared parts by type.

Families (see :data:`FAMILIES`)
-------------------------------
``airplanes`` (default)
    ``four_engine`` (four under-wing engines, low horizontal tail) vs ``tail_engine`` (two
    engines on the rear fuselage, T-tail). Mask: the wing engines + the low horizontal tail on
    a four-engine plane; the rear engines + the T-tail horizontal stabiliser on a tail-engine
    plane. Fuselage, wings and vertical fin are shared.
``airplanes_two``
    ``four_engine`` vs ``two_engine`` (the two engines sit exactly at the four-engine type's
    inner positions), both with a low tail. Mask: the *outer* engines of a four-engine plane;
    a two-engine plane has no distinctive part (empty mask).
``tails``
    ``low_tail`` vs ``t_tail``, both with the same two wing engines. Mask: the horizontal
    stabiliser on both types (a "curvature trap": the engines are the most curved parts
    and are not distinctive).
``synthetic_mix``
    ``chair`` (four legs or swivel column + disc base, armrests at random), ``table`` (four
    legs or pedestal column + disc base), ``lamp`` (disc base, pole, shade, bulb) and ``mug``
    (cylindrical body, handle). Mask: the *class-specific* parts, those whose kind occurs in
    no other class of the mix (:data:`MIX_PART_KIND`): a chair seat and a table top are both
    horizontal boards, legs are legs, swivel columns / pedestal columns / lamp poles / mug
    bodies are vertical cylinders and the swivel, pedestal and lamp bases are discs. Hence
    chair -> backrest (+ armrests when present), lamp -> shade + bulb, mug -> handle, and
    **table -> empty mask**: every table part also occurs in a chair (and column / disc in a
    lamp), so a table has no honest class-specific region.

Point labels: points are sampled uniformly by area on the whole mesh; the part of a point is
the part of its face; the mask is "the point's part is in the shape's distinctive parts".
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

__all__ = [
    "AIRPLANE_PARTS",
    "AIRPLANE_VARIANTS",
    "CHAIR_PARTS",
    "FAMILIES",
    "FRAMES",
    "LAMP_PARTS",
    "MIX_PART_KIND",
    "MUG_PARTS",
    "TABLE_PARTS",
    "FamilySpec",
    "PartMesh",
    "SyntheticSet",
    "make_airplane",
    "make_chair",
    "make_lamp",
    "make_mug",
    "make_synthetic_set",
    "make_table",
    "normalize_unit_sphere",
    "sample_part_points",
    "shared_part_frame",
    "write_mesh_folder",
]

AIRPLANE_PARTS: list[str] = [
    "fuselage",
    "wing",
    "vertical_tail",
    "horizontal_tail",
    "inner_wing_engine",
    "outer_wing_engine",
    "rear_engine",
]
"""Part list of every airplane (all variants index into this list; absent parts have no faces)."""

AIRPLANE_VARIANTS: tuple[str, ...] = ("four_engine", "two_engine", "tail_engine")
_DEFAULT_TAIL = {"four_engine": "low", "two_engine": "low", "tail_engine": "t"}

CHAIR_PARTS: list[str] = ["seat", "backrest", "armrest", "leg", "column", "base_disc"]
TABLE_PARTS: list[str] = ["tabletop", "leg", "column", "base_disc"]
LAMP_PARTS: list[str] = ["base_disc", "column", "shade", "bulb"]
MUG_PARTS: list[str] = ["mug_body", "handle"]

MIX_PART_KIND: dict[str, str] = {
    "seat": "horizontal_board",
    "tabletop": "horizontal_board",
    "backrest": "backrest",
    "armrest": "armrest",
    "leg": "leg",
    "column": "vertical_cylinder",
    "mug_body": "vertical_cylinder",
    "base_disc": "disc",
    "shade": "shade",
    "bulb": "bulb",
    "handle": "handle",
}
"""Geometric kind of each ``synthetic_mix`` part; a part is class-specific when its kind occurs
in no other class of the mix."""

_MIX_CLASS_PARTS: dict[str, list[str]] = {
    "chair": CHAIR_PARTS,
    "table": TABLE_PARTS,
    "lamp": LAMP_PARTS,
    "mug": MUG_PARTS,
}


def _class_specific(class_parts: dict[str, list[str]], kind: dict[str, str]) -> dict[str, list[str]]:
    """Parts of each class whose kind occurs in no other class."""
    out: dict[str, list[str]] = {}
    for c, parts in class_parts.items():
        other = {kind[p] for o, ps in class_parts.items() if o != c for p in ps}
        out[c] = [p for p in parts if kind[p] not in other]
    return out


_MIX_DISTINCTIVE = _class_specific(_MIX_CLASS_PARTS, MIX_PART_KIND)


# --------------------------------------------------------------------------------------------
# data classes
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# geometry helpers
# --------------------------------------------------------------------------------------------

_Piece = tuple[np.ndarray, np.ndarray, str]  # vertices, faces, part name


def _loft(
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


def _hexa(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A deformed box (12 triangles) from ``corners[a, b, c]`` (2, 2, 2, 3).

    The index axes (a, b, c) must map roughly onto (+x, +y, +z) to keep faces outward.
    """
    corners = np.asarray(corners, dtype=np.float64)
    verts = corners[_BOX_IDX[:, 0], _BOX_IDX[:, 1], _BOX_IDX[:, 2]]
    return verts, _BOX_FACES.copy()


def _box(lo: Sequence[float], hi: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box between corners ``lo`` and ``hi``."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return _BOX_IDX * (hi_a - lo_a) + lo_a, _BOX_FACES.copy()


def _cylinder(p0: Sequence[float], p1: Sequence[float], radius: float,
              sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder between two points (:func:`trimesh.creation.cylinder`)."""
    m = trimesh.creation.cylinder(radius=radius, segment=[p0, p1], sections=sections)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _mirror_y(piece: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Mirror through the x-z plane, flipping the winding to keep faces outward."""
    v, f = piece
    return v * np.array([1.0, -1.0, 1.0]), f[:, ::-1].copy()


def _rotate_y(piece: tuple[np.ndarray, np.ndarray], angle: float,
              pivot: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Rotate about an axis parallel to y through ``pivot`` (positive tilts +z toward +x)."""
    v, f = piece
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    p = np.asarray(pivot, dtype=np.float64)
    return (v - p) @ rot.T + p, f


def _sweep(path: np.ndarray, radius: float, sections: int,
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


def _assemble(pieces: list[_Piece], part_names: list[str], distinctive: list[str],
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


def _lerp(a: float | np.ndarray, b: float | np.ndarray, t: float) -> float | np.ndarray:
    return a + (b - a) * t


# --------------------------------------------------------------------------------------------
# airplanes
# --------------------------------------------------------------------------------------------


def _default_airplane_distinctive(variant: str, tail: str) -> list[str]:
    """Distinctive parts of an airplane against its natural partner type.

    four_engine <-> tail_engine (``airplanes``: engines, plus the horizontal tail when the two
    tails differ), two_engine with a low tail <-> four_engine (``airplanes_two``: none),
    two_engine with a T-tail <-> two_engine with a low tail (``tails``: horizontal tail).
    """
    if variant == "two_engine":
        return [] if tail == "low" else ["horizontal_tail"]
    if variant == "four_engine":
        engines, partner_tail = ["inner_wing_engine", "outer_wing_engine"], "t"
    else:
        engines, partner_tail = ["rear_engine"], "low"
    return engines + (["horizontal_tail"] if tail != partner_tail else [])


def make_airplane(
    variant: str,
    rng: np.random.Generator,
    tail: str | None = None,
    distinctive_parts: Sequence[str] | None = None,
) -> PartMesh:
    """A procedural airliner: fuselage, two wings, vertical fin, horizontal tail and engines.

    Every random parameter (also those of parts the variant does not build) is drawn in the
    same order for every variant, so planes built from identically seeded generators share
    bit-identical fuselage, wings, fin and horizontal-tail size, and the two-engine type's
    engines are exactly the four-engine type's inner engines.

    Args:
        variant: ``"four_engine"`` (4 under-wing nacelles with pylons), ``"two_engine"`` (the
            inner pair only) or ``"tail_engine"`` (no wing engines, 2 engines on the rear
            fuselage sides).
        rng: the generator all parameters are drawn from.
        tail: ``"low"`` (horizontal stabiliser on the rear fuselage) or ``"t"`` (on top of the
            fin); ``None`` = the variant's default (low for four/two engine, T for tail engine).
        distinctive_parts: override of the ground-truth distinctive parts; by default the parts
            that differ from the variant's natural partner (see module docstring).

    Returns:
        A :class:`PartMesh` indexing into :data:`AIRPLANE_PARTS`; length ~1 along +x, z up.
    """
    if variant not in AIRPLANE_VARIANTS:
        raise ValueError(f"unknown airplane variant {variant!r}; valid: {list(AIRPLANE_VARIANTS)}")
    tail = _DEFAULT_TAIL[variant] if tail is None else tail
    if tail not in ("low", "t"):
        raise ValueError(f"unknown tail {tail!r}; valid: 'low', 't'")
    u = rng.uniform
    # ---- shared parameters, always drawn in this order --------------------------------------
    length = 1.0
    fus_r = u(0.045, 0.065)
    nose_len = u(0.12, 0.18)
    tail_len = u(0.26, 0.34)
    tail_end_r = fus_r * u(0.12, 0.22)
    nose_drop = fus_r * u(0.1, 0.3)
    wing_half_span = u(0.42, 0.52)
    wing_root_chord = u(0.16, 0.22)
    wing_taper = u(0.25, 0.4)
    wing_sweep = np.deg2rad(u(22.0, 35.0))
    wing_dihedral = np.deg2rad(u(3.0, 7.0))
    wing_x = u(0.33, 0.40)
    wing_thick = u(0.09, 0.13)
    fin_root_chord = u(0.14, 0.20)
    fin_height = u(0.12, 0.17)
    fin_taper = u(0.55, 0.8)
    fin_sweep = np.deg2rad(u(30.0, 45.0))
    fin_gap = u(0.005, 0.03)
    ht_half_span = u(0.15, 0.20)
    ht_root_chord = u(0.08, 0.12)
    ht_taper = u(0.4, 0.6)
    ht_sweep = np.deg2rad(u(25.0, 35.0))
    ht_dihedral = np.deg2rad(u(0.0, 5.0))
    ht_low_gap = u(0.0, 0.025)
    ht_t_shift = u(0.0, 0.3)
    eng_r = u(0.022, 0.03)
    eng_len = u(0.10, 0.14)
    eng_gap = u(0.3, 0.6)
    eng_inner = u(0.26, 0.36)
    eng_outer = u(0.58, 0.70)
    rear_r = u(0.024, 0.032)
    rear_len = u(0.11, 0.15)
    rear_x = u(0.0, 0.06)
    rear_gap = u(0.4, 0.8)
    # ---- fuselage ----------------------------------------------------------------------------
    tail_start = length - tail_len

    def radius_at(x: float) -> tuple[float, float]:
        """(radius, centre z) of the fuselage cross-section at x."""
        if x < nose_len:
            s = x / nose_len
            return fus_r * np.sqrt(max(1.0 - (1.0 - s) ** 2, 0.0)), -nose_drop * (1.0 - s) ** 2
        if x <= tail_start:
            return fus_r, 0.0
        s = (x - tail_start) / tail_len
        r = fus_r + (tail_end_r - fus_r) * (3 * s**2 - 2 * s**3)
        return r, fus_r - r  # flat top line at z = fus_r

    xs = np.concatenate([
        nose_len * (1.0 - np.cos(np.linspace(0.0, np.pi / 2, 9))),
        np.linspace(nose_len, tail_start, 4)[1:],
        np.linspace(tail_start, length, 9)[1:],
    ])
    prof = np.array([radius_at(x) for x in xs])
    centers = np.stack([xs, np.zeros_like(xs), prof[:, 1]], axis=1)
    pieces: list[_Piece] = [(*_loft(centers, prof[:, 0], sections=20, axis="x"), "fuselage")]

    # ---- wings -------------------------------------------------------------------------------
    def lifting_surface(root_le: np.ndarray, root_chord: float, half_span: float, taper: float,
                        sweep: float, dihedral: float, thick: float) -> dict[str, np.ndarray]:
        """Right-hand (+y) swept trapezoid slab; returns its defining root/tip sections."""
        tip_chord = root_chord * taper
        tip_le = root_le + np.array(
            [half_span * np.tan(sweep), half_span, half_span * np.tan(dihedral)]
        )
        return {"root_le": root_le, "tip_le": tip_le, "root_c": np.array(root_chord),
                "tip_c": np.array(tip_chord), "root_t": np.array(thick * root_chord),
                "tip_t": np.array(thick * tip_chord)}

    def slab(sec: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        corners = np.zeros((2, 2, 2, 3))
        for b, (le, c, t) in enumerate([(sec["root_le"], sec["root_c"], sec["root_t"]),
                                        (sec["tip_le"], sec["tip_c"], sec["tip_t"])]):
            for a in (0, 1):
                for cz in (0, 1):
                    corners[a, b, cz] = le + np.array([a * c, 0.0, (cz - 0.5) * t])
        return _hexa(corners)

    wing_z = -0.45 * fus_r
    wing_root_y = 0.85 * fus_r
    wing = lifting_surface(np.array([wing_x, wing_root_y, wing_z]), wing_root_chord,
                           wing_half_span - wing_root_y, wing_taper, wing_sweep, wing_dihedral,
                           wing_thick)
    right = slab(wing)
    pieces += [(*right, "wing"), (*_mirror_y(right), "wing")]

    # ---- vertical fin ------------------------------------------------------------------------
    fin_le = length - fin_root_chord - fin_gap
    fin_tip_chord = fin_root_chord * fin_taper
    fin_tip_le = fin_le + fin_height * np.tan(fin_sweep)
    fin_top = fus_r + fin_height
    fin_t = 0.08
    corners = np.zeros((2, 2, 2, 3))
    for cz, (le, c, z) in enumerate([(fin_le, fin_root_chord, 0.8 * fus_r),
                                     (fin_tip_le, fin_tip_chord, fin_top)]):
        for a in (0, 1):
            for b in (0, 1):
                corners[a, b, cz] = [le + a * c, (b - 0.5) * fin_t * c, z]
    pieces.append((*_hexa(corners), "vertical_tail"))

    # ---- horizontal tail ---------------------------------------------------------------------
    if tail == "low":
        ht_le = length - ht_root_chord - ht_low_gap
        r_loc, z_loc = radius_at(ht_le + 0.5 * ht_root_chord)
        ht_root = np.array([ht_le, 0.6 * r_loc, z_loc])
        ht_span = ht_half_span
    else:
        ht_root = np.array([fin_tip_le + ht_t_shift * fin_tip_chord, 0.0, fin_top])
        ht_span = ht_half_span + 0.6 * fus_r
    ht = lifting_surface(ht_root, ht_root_chord, ht_span, ht_taper, ht_sweep, ht_dihedral, 0.08)
    right = slab(ht)
    pieces += [(*right, "horizontal_tail"), (*_mirror_y(right), "horizontal_tail")]

    # ---- engines -----------------------------------------------------------------------------
    def nacelle(front: np.ndarray, radius: float, nac_len: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.array([0.0, 0.12, 0.6, 1.0])
        c = front + np.outer(t * nac_len, [1.0, 0.0, 0.0])
        return _loft(c, radius * np.array([0.9, 1.0, 1.0, 0.65]), sections=16, axis="x")

    def wing_engine(f: float) -> list[tuple[np.ndarray, np.ndarray]]:
        le = _lerp(wing["root_le"], wing["tip_le"], f)
        chord = float(_lerp(wing["root_c"], wing["tip_c"], f))
        thick = float(_lerp(wing["root_t"], wing["tip_t"], f))
        bottom = le[2] - 0.5 * thick
        zc = bottom - eng_gap * eng_r - eng_r
        front = np.array([le[0] - 0.45 * eng_len, le[1], zc])
        x0 = front[0] + 0.3 * eng_len
        x1 = min(front[0] + eng_len, le[0] + 0.45 * chord)
        py = 0.18 * eng_r
        pylon = _box([x0, le[1] - py, zc + 0.7 * eng_r], [x1, le[1] + py, bottom + 0.4 * thick])
        return [nacelle(front, eng_r, eng_len), pylon]

    def add_pair(parts: list[tuple[np.ndarray, np.ndarray]], name: str) -> None:
        for p in parts:
            pieces.append((*p, name))
        for p in parts:
            pieces.append((*_mirror_y(p), name))

    if variant in ("four_engine", "two_engine"):
        add_pair(wing_engine(eng_inner), "inner_wing_engine")
    if variant == "four_engine":
        add_pair(wing_engine(eng_outer), "outer_wing_engine")
    if variant == "tail_engine":
        x0 = tail_start + rear_x
        r_loc, z_loc = radius_at(x0 + 0.5 * rear_len)
        yc = r_loc + rear_gap * rear_r + rear_r
        zc = z_loc + 0.35 * r_loc
        front = np.array([x0, yc, zc])
        pt = 0.18 * rear_r
        pylon = _box([x0 + 0.3 * rear_len, 0.5 * r_loc, zc - pt],
                     [x0 + 0.8 * rear_len, yc - 0.7 * rear_r, zc + pt])
        add_pair([nacelle(front, rear_r, rear_len), pylon], "rear_engine")

    if distinctive_parts is None:
        distinctive = _default_airplane_distinctive(variant, tail)
    else:
        distinctive = list(distinctive_parts)
    shape_type = variant if tail == _DEFAULT_TAIL[variant] else f"{variant}_{tail}_tail"
    return _assemble(pieces, AIRPLANE_PARTS, distinctive, shape_type)


# --------------------------------------------------------------------------------------------
# furniture and objects (synthetic_mix)
# --------------------------------------------------------------------------------------------


def _present(parts: list[str], built: set[str]) -> list[str]:
    return [p for p in parts if p in built]


def make_chair(rng: np.random.Generator, base: str = "legs", armrests: bool | None = None,
               distinctive_parts: Sequence[str] | None = None) -> PartMesh:
    """A chair: seat, tilted backrest, four legs or a swivel column on a disc, optional armrests.

    The seat faces -x (backrest at +x). All parameters, including the armrest coin flip, are
    drawn for every call in the same order, so ``base`` and ``armrests`` do not change the
    other parts of identically seeded chairs.

    Args:
        rng: parameter generator.
        base: ``"legs"`` or ``"swivel"`` (column + disc base).
        armrests: force armrests on / off; ``None`` = a fair coin drawn from ``rng``.
        distinctive_parts: override; default = the ``synthetic_mix`` class-specific parts
            present (backrest, armrest).

    Returns:
        A :class:`PartMesh` indexing into :data:`CHAIR_PARTS`.
    """
    if base not in ("legs", "swivel"):
        raise ValueError(f"unknown chair base {base!r}; valid: 'legs', 'swivel'")
    u = rng.uniform
    w, d, h, t = u(0.40, 0.52), u(0.38, 0.50), u(0.40, 0.48), u(0.03, 0.05)
    back_h, back_t, tilt = u(0.35, 0.55), u(0.025, 0.04), np.deg2rad(u(0.0, 12.0))
    leg_w, leg_in = u(0.03, 0.05), u(0.0, 0.03)
    col_r, disc_r, disc_t = u(0.025, 0.04), u(0.22, 0.30), u(0.03, 0.05)
    arm_h, arm_w = u(0.18, 0.25), u(0.04, 0.06)
    coin = bool(rng.random() < 0.5)
    arms = coin if armrests is None else bool(armrests)

    pieces: list[_Piece] = [(*_box([-d / 2, -w / 2, h - t], [d / 2, w / 2, h]), "seat")]
    back = _box([d / 2 - back_t, -w / 2, h], [d / 2, w / 2, h + back_h])
    pieces.append((*_rotate_y(back, tilt, [d / 2, 0.0, h]), "backrest"))
    if base == "legs":
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx = sx * (d / 2 - leg_in - leg_w / 2)
                cy = sy * (w / 2 - leg_in - leg_w / 2)
                pieces.append((*_box([cx - leg_w / 2, cy - leg_w / 2, 0.0],
                                     [cx + leg_w / 2, cy + leg_w / 2, h - t]), "leg"))
    else:
        pieces.append((*_cylinder([0, 0, disc_t], [0, 0, h - t], col_r), "column"))
        pieces.append((*_cylinder([0, 0, 0], [0, 0, disc_t], disc_r, sections=32), "base_disc"))
    if arms:
        for sy in (-1, 1):
            y0, y1 = sorted((sy * w / 2, sy * (w / 2 - arm_w)))
            pieces.append((*_box([-d / 2 + 0.03, y0, h + arm_h - 0.03], [d / 2, y1, h + arm_h]),
                           "armrest"))
            pieces.append((*_box([-d / 2 + 0.05, y0 + 0.01, h], [-d / 2 + 0.09, y1 - 0.01,
                                                                 h + arm_h - 0.03]), "armrest"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["chair"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return _assemble(pieces, CHAIR_PARTS, distinctive, "chair")


def make_table(rng: np.random.Generator, base: str = "legs",
               distinctive_parts: Sequence[str] | None = None) -> PartMesh:
    """A table: rectangular top on four legs or on a pedestal (column + disc base).

    In ``synthetic_mix`` a table has **no** class-specific part: its top is a horizontal board
    like a chair seat, its legs are chair legs, and column / disc base also occur in swivel
    chairs and lamps. Its default ``distinctive_parts`` is therefore empty.

    Args:
        rng: parameter generator (all parameters drawn whatever the base).
        base: ``"legs"`` or ``"pedestal"``.
        distinctive_parts: override of the (empty) default.

    Returns:
        A :class:`PartMesh` indexing into :data:`TABLE_PARTS`.
    """
    if base not in ("legs", "pedestal"):
        raise ValueError(f"unknown table base {base!r}; valid: 'legs', 'pedestal'")
    u = rng.uniform
    tl, tw, th, tt = u(0.9, 1.6), u(0.6, 0.9), u(0.70, 0.78), u(0.03, 0.05)
    leg_w, leg_in = u(0.04, 0.07), u(0.02, 0.08)
    col_r, disc_f, disc_t = u(0.04, 0.07), u(0.30, 0.45), u(0.03, 0.05)
    pieces: list[_Piece] = [(*_box([-tl / 2, -tw / 2, th - tt], [tl / 2, tw / 2, th]), "tabletop")]
    if base == "legs":
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx = sx * (tl / 2 - leg_in - leg_w / 2)
                cy = sy * (tw / 2 - leg_in - leg_w / 2)
                pieces.append((*_box([cx - leg_w / 2, cy - leg_w / 2, 0.0],
                                     [cx + leg_w / 2, cy + leg_w / 2, th - tt]), "leg"))
    else:
        pieces.append((*_cylinder([0, 0, disc_t], [0, 0, th - tt], col_r), "column"))
        pieces.append((*_cylinder([0, 0, 0], [0, 0, disc_t], disc_f * min(tl, tw), sections=32),
                       "base_disc"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["table"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return _assemble(pieces, TABLE_PARTS, distinctive, "table")


def make_lamp(rng: np.random.Generator,
              distinctive_parts: Sequence[str] | None = None) -> PartMesh:
    """A desk lamp: disc base, thin pole (part ``column``), open conical shade, spherical bulb.

    Args:
        rng: parameter generator.
        distinctive_parts: override; default = shade + bulb (class-specific in the mix).

    Returns:
        A :class:`PartMesh` indexing into :data:`LAMP_PARTS`.
    """
    u = rng.uniform
    base_r, base_t = u(0.08, 0.14), u(0.015, 0.03)
    pole_r, pole_h = u(0.008, 0.014), u(0.30, 0.60)
    shade_r0 = u(0.12, 0.20)
    shade_r1 = shade_r0 * u(0.45, 0.75)
    shade_h = u(0.12, 0.22)
    bulb_r = u(0.03, 0.05)
    z0 = pole_h - 0.4 * shade_h
    pieces: list[_Piece] = [
        (*_cylinder([0, 0, 0], [0, 0, base_t], base_r, sections=32), "base_disc"),
        (*_cylinder([0, 0, base_t], [0, 0, pole_h], pole_r, sections=12), "column"),
        (*_loft(np.array([[0, 0, z0], [0, 0, z0 + shade_h]]), np.array([shade_r0, shade_r1]),
                sections=32, axis="z", cap_start=False, cap_end=False), "shade"),
    ]
    bulb = trimesh.creation.icosphere(subdivisions=2, radius=bulb_r)
    pieces.append((np.asarray(bulb.vertices) + [0.0, 0.0, pole_h + 0.8 * bulb_r],
                   np.asarray(bulb.faces, dtype=np.int64), "bulb"))
    distinctive = (list(_MIX_DISTINCTIVE["lamp"]) if distinctive_parts is None
                   else list(distinctive_parts))
    return _assemble(pieces, LAMP_PARTS, distinctive, "lamp")


def make_mug(rng: np.random.Generator,
             distinctive_parts: Sequence[str] | None = None) -> PartMesh:
    """A mug: thick-walled cylindrical body with a bottom, and a C-shaped tube handle at +x.

    Args:
        rng: parameter generator.
        distinctive_parts: override; default = handle (the body counts as a vertical cylinder,
            a kind shared with columns and poles).

    Returns:
        A :class:`PartMesh` indexing into :data:`MUG_PARTS`.
    """
    u = rng.uniform
    r_out, h = u(0.04, 0.055), u(0.08, 0.12)
    wall, bottom = u(0.004, 0.007), u(0.006, 0.01)
    a, b = u(0.28, 0.38) * h, u(0.5, 0.9) * r_out
    r_t = u(0.006, 0.01)
    r_in = r_out - wall
    prof_c = np.array([[0, 0, 0], [0, 0, h], [0, 0, h], [0, 0, bottom]], dtype=np.float64)
    body = _loft(prof_c, np.array([r_out, r_out, r_in, r_in]), sections=32, axis="z")
    th = np.linspace(-np.pi / 2, np.pi / 2, 17)
    path = np.stack([r_out - 0.5 * wall + b * np.cos(th), np.zeros_like(th),
                     0.5 * h + a * np.sin(th)], axis=1)
    pieces: list[_Piece] = [(*body, "mug_body"), (*_sweep(path, r_t, sections=12), "handle")]
    distinctive = (list(_MIX_DISTINCTIVE["mug"]) if distinctive_parts is None
                   else list(distinctive_parts))
    return _assemble(pieces, MUG_PARTS, distinctive, "mug")


# --------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------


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


def normalize_unit_sphere(points: np.ndarray) -> np.ndarray:
    """Centre on the mean and scale so the largest norm is 1 (PointNet ModelNet h5 convention).

    Works on (P, 3) or batched (..., P, 3) arrays (each cloud independently); keeps float dtypes.
    """
    pts = np.asarray(points)
    if not np.issubdtype(pts.dtype, np.floating):
        pts = pts.astype(np.float32)
    work = pts.astype(np.float64)
    work = work - work.mean(axis=-2, keepdims=True)
    scale = np.linalg.norm(work, axis=-1).max(axis=-1)[..., None, None]
    work = work / np.where(scale > 0, scale, 1.0)
    return work.astype(pts.dtype)


# --------------------------------------------------------------------------------------------
# families
# --------------------------------------------------------------------------------------------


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
        _union(CHAIR_PARTS, TABLE_PARTS, LAMP_PARTS, MUG_PARTS), _build_mix,
        "chair/table/lamp/mug; mask = class-specific parts (backrest+armrest, none, "
        "shade+bulb, handle)",
        # different classes share no geometry by construction, so there is no common part
        # to anchor a frame on: each shape fills the unit sphere
        frame="unit_sphere",
    ),
}
"""The synthetic families by name (see the module docstring for the ground truth)."""


def _family(family: str) -> FamilySpec:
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
    family: str,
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
        family: a key of :data:`FAMILIES`.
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
        family=family,
    )


def write_mesh_folder(
    family: str,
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
