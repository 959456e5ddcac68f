"""The type benchmark: pair folders and one-type folders that the ``preset=meshes`` defaults are
chosen on (:data:`TYPE_BENCHMARK`).

Every folder draws every proportion of its shapes independently over at least +-``spread`` of
its mean (:class:`~distinct.data.synthetic.draws.ParameterDraw`), so the largest variation
of a folder is a continuum of proportions and its types, when it has any, differ in

- ``small_part``: one small part present or absent (four vs two wing engines, a lamp's bulb);
- ``placement``: the same part in another place (wing vs rear engines, a knob on top vs on
  the side);
- ``shape``: a part of another shape (straight vs swept wing, legs vs a swivel base);
- ``several``: several parts at once (four wing engines and a low tail vs rear engines and a
  T-tail; a chair vs a table);
- ``one_type``: nothing: a negative control, where the right answer is "no types".

Each folder belongs to the ``choose`` part (settings may be chosen on it), the ``heldout`` part
(reported only) or the ``fresh`` part (added after settings had been chosen with a look at
held-out results; reported only, never looked at before). The ground-truth masks are the
parts the folder's types differ in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .airplanes import AIRPLANE_PARTS, make_airplane
from .blocks import BLOCK_PARTS, make_block
from .furniture import (
    CHAIR_PARTS,
    LAMP_PARTS,
    MUG_PARTS,
    TABLE_PARTS,
    make_chair,
    make_lamp,
    make_mug,
    make_table,
)
from .primitives import PartMesh
from .sets import FamilySpec

__all__ = ["BENCHMARK_KINDS", "BenchmarkFolder", "TYPE_BENCHMARK"]

BENCHMARK_KINDS = ("small_part", "placement", "shape", "several", "one_type")
Builder = Callable[[np.random.Generator, float], PartMesh]


@dataclass(frozen=True)
class BenchmarkFolder:
    """One folder of the type benchmark.

    Attributes:
        spec: the family (types, parts, builder) with the folder's spread applied.
        domain: ``airplanes``, ``furniture`` or ``primitives``.
        kind: one of :data:`BENCHMARK_KINDS`.
        split: ``choose``, ``heldout`` or ``fresh``.
        spread: the nuisance spread of every proportion.
        shared_geometry: whether the types are one builder with options, so that the parts
            outside the masks are identical for identically seeded shapes; ``False`` for
            types of different classes (a chair vs a table), whose mask is the parts whose
            kind the other class lacks.
    """

    spec: FamilySpec
    domain: str
    kind: str
    split: str
    spread: float
    shared_geometry: bool = True

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def num_types(self) -> int:
        return len(self.spec.class_names)


def _folder(name: str, domain: str, kind: str, split: str, spread: float,
            part_names: list[str], types: dict[str, Builder], description: str,
            shared_geometry: bool = True) -> BenchmarkFolder:
    def build(cls: str, rng: np.random.Generator) -> PartMesh:
        pm = types[cls](rng, spread)
        pm.shape_type = cls
        return pm

    spec = FamilySpec(name, tuple(types), tuple(part_names), build, description,
                      frame="unit_sphere")
    return BenchmarkFolder(spec, domain, kind, split, spread, shared_geometry)


def _plane(variant: str, tail: str = "low", parts: tuple[str, ...] = (),
           ranges: dict | None = None) -> Builder:
    return lambda rng, s: make_airplane(variant, rng, tail=tail, distinctive_parts=list(parts),
                                        spread=s, ranges=ranges)


def _chair(parts: tuple[str, ...], base: str = "legs", arms: bool = False,
           ranges: dict | None = None) -> Builder:
    return lambda rng, s: make_chair(rng, base=base, armrests=arms, distinctive_parts=list(parts),
                                     spread=s, ranges=ranges)


def _table(parts: tuple[str, ...], base: str = "legs", ranges: dict | None = None) -> Builder:
    return lambda rng, s: make_table(rng, base=base, distinctive_parts=list(parts), spread=s,
                                     ranges=ranges)


def _lamp(parts: tuple[str, ...], bulb: bool = True, ranges: dict | None = None) -> Builder:
    return lambda rng, s: make_lamp(rng, distinctive_parts=list(parts), bulb=bulb, spread=s,
                                    ranges=ranges)


def _mug(parts: tuple[str, ...], handle: bool = True) -> Builder:
    return lambda rng, s: make_mug(rng, distinctive_parts=list(parts), handle=handle, spread=s)


def _block(parts: tuple[str, ...], knob: str = "top", shape: str = "round",
           handle: bool = False) -> Builder:
    return lambda rng, s: make_block(rng, knob=knob, knob_shape=shape, handle=handle,
                                     distinctive_parts=list(parts), spread=s)


_ENG, _OUT, _HT = "inner_wing_engine", "outer_wing_engine", "horizontal_tail"
_SWIVEL = ("column", "base_disc")
_STRAIGHT_WING = {"wing_sweep": (0.0, 5.0), "wing_taper": (0.8, 1.0)}  # rectangular, unswept
_DRUM_SHADE = {"shade_r1": (0.95, 1.05)}  # a shade as wide at the top as at the bottom
_FOLDERS = [
    # ---- airplanes -----------------------------------------------------------------------
    _folder("air_four_vs_two_engines", "airplanes", "small_part", "heldout", 0.2, AIRPLANE_PARTS,
            {"four_engine": _plane("four_engine", parts=(_OUT,)),
             "two_engine": _plane("two_engine")},
            "four vs two wing engines (the paper's Fig. 8 pair); mask: the outer engines"),
    _folder("air_two_vs_no_engines", "airplanes", "small_part", "choose", 0.3, AIRPLANE_PARTS,
            {"two_engine": _plane("two_engine", parts=(_ENG,)),
             "glider": _plane("no_engine")},
            "two wing engines vs none; mask: the engines"),
    _folder("air_wing_vs_rear_engines", "airplanes", "placement", "heldout", 0.25,
            AIRPLANE_PARTS,
            {"wing_engine": _plane("two_engine", parts=(_ENG,)),
             "rear_engine": _plane("tail_engine", tail="low", parts=("rear_engine",))},
            "two engines under the wings vs on the rear fuselage; mask: the engines"),
    _folder("air_low_vs_t_tail", "airplanes", "placement", "heldout", 0.2, AIRPLANE_PARTS,
            {"low_tail": _plane("two_engine", parts=(_HT,)),
             "t_tail": _plane("two_engine", tail="t", parts=(_HT,))},
            "horizontal tail on the fuselage vs on top of the fin; mask: the horizontal tail"),
    _folder("air_engine_span", "airplanes", "placement", "choose", 0.2, AIRPLANE_PARTS,
            {"inboard": _plane("two_engine", parts=(_ENG,)),
             "outboard": _plane("two_engine", parts=(_ENG,),
                                ranges={"eng_inner": (0.58, 0.70)})},
            "two wing engines near the fuselage vs far out; mask: the engines"),
    _folder("air_straight_vs_swept", "airplanes", "shape", "heldout", 0.2, AIRPLANE_PARTS,
            {"straight": _plane("two_engine", parts=("wing", _ENG),
                                ranges=_STRAIGHT_WING),
             "swept": _plane("two_engine", parts=("wing", _ENG))},
            "straight rectangular vs swept tapered wing; mask: the wings and the engines "
            "they carry"),
    _folder("air_fin_size", "airplanes", "shape", "choose", 0.2, AIRPLANE_PARTS,
            {"short_fin": _plane("two_engine", parts=("vertical_tail",),
                                 ranges={"fin_height": (0.07, 0.09)}),
             "tall_fin": _plane("two_engine", parts=("vertical_tail",),
                                ranges={"fin_height": (0.2, 0.25)})},
            "short vs tall fin; mask: the fin"),
    _folder("air_four_vs_tail_engines", "airplanes", "several", "heldout", 0.25, AIRPLANE_PARTS,
            {"four_engine": _plane("four_engine", parts=(_ENG, _OUT, _HT)),
             "tail_engine": _plane("tail_engine", tail="t", parts=("rear_engine", _HT))},
            "four wing engines + low tail vs rear engines + T-tail; mask: engines + tail"),
    # ---- furniture -----------------------------------------------------------------------
    _folder("chair_arms", "furniture", "small_part", "heldout", 0.2, CHAIR_PARTS,
            {"armchair": _chair(("armrest",), arms=True), "chair": _chair(())},
            "chairs with vs without armrests; mask: the armrests"),
    _folder("lamp_bulb", "furniture", "small_part", "choose", 0.25, LAMP_PARTS,
            {"bulb": _lamp(("bulb",)), "no_bulb": _lamp((), bulb=False)},
            "lamps with vs without a bulb; mask: the bulb"),
    _folder("mug_handle", "furniture", "small_part", "heldout", 0.2, MUG_PARTS,
            {"handle": _mug(("handle",)), "no_handle": _mug((), handle=False)},
            "mugs with vs without a handle; mask: the handle"),
    _folder("table_leg_inset", "furniture", "placement", "heldout", 0.2, TABLE_PARTS,
            {"corner_legs": _table(("leg",)),
             "inset_legs": _table(("leg",), ranges={"leg_in": (0.12, 0.16)})},
            "table legs at the corners vs set in under the top; mask: the legs"),
    _folder("chair_back_tilt", "furniture", "placement", "choose", 0.2, CHAIR_PARTS,
            {"upright": _chair(("backrest",), ranges={"tilt": (0.0, 4.0)}),
             "reclined": _chair(("backrest",), ranges={"tilt": (25.0, 32.0)})},
            "upright vs reclined backrest; mask: the backrest"),
    _folder("chair_base", "furniture", "shape", "heldout", 0.25, CHAIR_PARTS,
            {"legs": _chair(("leg",)), "swivel": _chair(_SWIVEL, base="swivel")},
            "four legs vs a swivel column on a disc; mask: the base"),
    _folder("table_base", "furniture", "shape", "heldout", 0.2, TABLE_PARTS,
            {"legs": _table(("leg",)), "pedestal": _table(_SWIVEL, base="pedestal")},
            "four legs vs a pedestal; mask: the base"),
    _folder("lamp_shade", "furniture", "shape", "choose", 0.2, LAMP_PARTS,
            {"cone": _lamp(("shade",), ranges={"shade_r1": (0.4, 0.55)}),
             "drum": _lamp(("shade",), ranges=_DRUM_SHADE)},
            "conical vs cylindrical shade; mask: the shade"),
    _folder("chair_vs_table", "furniture", "several", "heldout", 0.2,
            list(dict.fromkeys(CHAIR_PARTS + TABLE_PARTS)),
            {"chair": _chair(("backrest",)), "table": _table(())},
            "chairs vs tables; mask: the backrest", shared_geometry=False),
    # ---- primitives ----------------------------------------------------------------------
    _folder("block_knob", "primitives", "small_part", "heldout", 0.25, BLOCK_PARTS,
            {"knob": _block(("knob",)), "plain": _block((), knob="none")},
            "a block with vs without a knob; mask: the knob"),
    _folder("block_handle", "primitives", "small_part", "choose", 0.2, BLOCK_PARTS,
            {"handle": _block(("handle",), knob="none", handle=True),
             "plain": _block((), knob="none")},
            "a block with vs without a handle; mask: the handle"),
    _folder("block_knob_place", "primitives", "placement", "choose", 0.25, BLOCK_PARTS,
            {"top": _block(("knob",)), "side": _block(("knob",), knob="side")},
            "a knob on top vs on the side; mask: the knob"),
    _folder("block_knob_shape", "primitives", "shape", "heldout", 0.2, BLOCK_PARTS,
            {"round": _block(("knob",)), "square": _block(("knob",), shape="square")},
            "a round vs a square knob; mask: the knob"),
    _folder("block_knob_and_handle", "primitives", "several", "choose", 0.3, BLOCK_PARTS,
            {"fitted": _block(("knob", "handle"), handle=True),
             "plain": _block((), knob="none")},
            "a block with a knob and a handle vs a plain block; mask: knob and handle"),
    # ---- one type: negative controls -----------------------------------------------------
    _folder("one_two_engine_planes", "airplanes", "one_type", "heldout", 0.2, AIRPLANE_PARTS,
            {"two_engine": _plane("two_engine")}, "two-engine planes only"),
    _folder("one_four_engine_planes", "airplanes", "one_type", "choose", 0.25, AIRPLANE_PARTS,
            {"four_engine": _plane("four_engine")}, "four-engine planes only"),
    _folder("one_chairs", "furniture", "one_type", "heldout", 0.25, CHAIR_PARTS,
            {"chair": _chair(())}, "chairs without armrests only"),
    _folder("one_lamps", "furniture", "one_type", "choose", 0.2, LAMP_PARTS,
            {"lamp": _lamp(())}, "lamps only"),
    _folder("one_tables", "furniture", "one_type", "heldout", 0.2, TABLE_PARTS,
            {"table": _table(())}, "tables with legs only"),
    _folder("one_blocks", "primitives", "one_type", "heldout", 0.3, BLOCK_PARTS,
            {"block": _block(())}, "blocks with a knob only"),
    # ---- fresh: a second held-out sample of pairs and controls ---------------------------
    _folder("air_glider_vs_four_engines", "airplanes", "small_part", "fresh", 0.25,
            AIRPLANE_PARTS,
            {"four_engine": _plane("four_engine", parts=(_ENG, _OUT)),
             "glider": _plane("no_engine")},
            "four wing engines vs none; mask: the engines"),
    _folder("air_four_engines_t_tail", "airplanes", "placement", "fresh", 0.25, AIRPLANE_PARTS,
            {"low_tail": _plane("four_engine", parts=(_HT,)),
             "t_tail": _plane("four_engine", tail="t", parts=(_HT,))},
            "four-engine planes with a low vs a T-tail; mask: the horizontal tail"),
    _folder("air_rear_engine_wings", "airplanes", "shape", "fresh", 0.25, AIRPLANE_PARTS,
            {"straight": _plane("tail_engine", parts=("wing",),
                                ranges=_STRAIGHT_WING),
             "swept": _plane("tail_engine", parts=("wing",))},
            "rear-engine planes with straight vs swept wings; mask: the wings"),
    _folder("swivel_chair_arms", "furniture", "small_part", "fresh", 0.25, CHAIR_PARTS,
            {"armchair": _chair(("armrest",), base="swivel", arms=True),
             "chair": _chair((), base="swivel")},
            "swivel chairs with vs without armrests; mask: the armrests"),
    _folder("drum_lamp_bulb", "furniture", "small_part", "fresh", 0.2, LAMP_PARTS,
            {"bulb": _lamp(("bulb",), ranges=_DRUM_SHADE),
             "no_bulb": _lamp((), bulb=False, ranges=_DRUM_SHADE)},
            "drum-shaded lamps with vs without a bulb; mask: the bulb"),
    _folder("armchair_vs_table", "furniture", "several", "fresh", 0.25,
            list(dict.fromkeys(CHAIR_PARTS + TABLE_PARTS)),
            {"armchair": _chair(("backrest", "armrest"), arms=True), "table": _table(())},
            "armchairs vs tables; mask: the backrest and armrests", shared_geometry=False),
    _folder("block_handle_vs_knob", "primitives", "several", "fresh", 0.25, BLOCK_PARTS,
            {"handle": _block(("handle",), knob="none", handle=True),
             "knob": _block(("knob",))},
            "a block with a handle vs with a knob; mask: the handle and the knob"),
    _folder("block_side_knob_shape", "primitives", "shape", "fresh", 0.25, BLOCK_PARTS,
            {"round": _block(("knob",), knob="side"),
             "square": _block(("knob",), knob="side", shape="square")},
            "a round vs a square knob on the side; mask: the knob"),
    _folder("one_gliders", "airplanes", "one_type", "fresh", 0.25, AIRPLANE_PARTS,
            {"glider": _plane("no_engine")}, "planes without engines only"),
    _folder("one_swivel_chairs", "furniture", "one_type", "fresh", 0.25, CHAIR_PARTS,
            {"chair": _chair((), base="swivel")}, "swivel chairs without armrests only"),
    _folder("one_mugs", "furniture", "one_type", "fresh", 0.25, MUG_PARTS,
            {"mug": _mug(())}, "mugs with a handle only"),
]

TYPE_BENCHMARK: dict[str, BenchmarkFolder] = {f.name: f for f in _FOLDERS}
"""The benchmark's folders by name: 30 pairs and 9 one-type folders."""
