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

from .airplanes import AIRPLANE_PARTS, AIRPLANE_VARIANTS, make_airplane
from .frames import FRAMES, sample_part_points, shared_part_frame
from .furniture import (
    CHAIR_PARTS,
    LAMP_PARTS,
    MIX_PART_KIND,
    MUG_PARTS,
    TABLE_PARTS,
    make_chair,
    make_lamp,
    make_mug,
    make_table,
)
from .primitives import PartMesh
from .sets import FAMILIES, FamilySpec, SyntheticSet, make_synthetic_set, write_mesh_folder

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
    "sample_part_points",
    "shared_part_frame",
    "write_mesh_folder",
]
