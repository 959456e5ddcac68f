"""Chairs, tables, lamps and mugs (the ``synthetic_mix`` family) and its class-specific parts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import trimesh

from .draws import ParameterDraw
from .primitives import PartMesh, Piece, assemble, box, cylinder, loft, rotate_y, sweep

__all__ = [
    "CHAIR_PARTS",
    "LAMP_PARTS",
    "MIX_CLASS_PARTS",
    "MIX_PART_KIND",
    "MUG_PARTS",
    "TABLE_PARTS",
    "make_chair",
    "make_lamp",
    "make_mug",
    "make_table",
]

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

MIX_CLASS_PARTS: dict[str, list[str]] = {
    "chair": CHAIR_PARTS,
    "table": TABLE_PARTS,
    "lamp": LAMP_PARTS,
    "mug": MUG_PARTS,
}
"""The ``synthetic_mix`` classes, in label order, and their part lists."""


def _class_specific(class_parts: dict[str, list[str]], kind: dict[str, str]) -> dict[str, list[str]]:
    """Parts of each class whose kind occurs in no other class."""
    out: dict[str, list[str]] = {}
    for c, parts in class_parts.items():
        other = {kind[p] for o, ps in class_parts.items() if o != c for p in ps}
        out[c] = [p for p in parts if kind[p] not in other]
    return out


_MIX_DISTINCTIVE = _class_specific(MIX_CLASS_PARTS, MIX_PART_KIND)


def _present(parts: list[str], built: set[str]) -> list[str]:
    return [p for p in parts if p in built]


def make_chair(rng: np.random.Generator, base: str = "legs", armrests: bool | None = None,
               distinctive_parts: Sequence[str] | None = None, spread: float = 0.0,
               ranges: Mapping[str, tuple[float, float]] | None = None) -> PartMesh:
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
        spread, ranges: nuisance spread and named range replacements of the parameters
            (:class:`~distinct.data.synthetic.draws.ParameterDraw`); 0 and ``None`` keep the
            default ranges.

    Returns:
        A :class:`PartMesh` indexing into :data:`CHAIR_PARTS`.
    """
    if base not in ("legs", "swivel"):
        raise ValueError(f"unknown chair base {base!r}; valid: 'legs', 'swivel'")
    u = ParameterDraw(rng, spread, ranges)
    w, d, h, t = u(0.40, 0.52, "w"), u(0.38, 0.50, "d"), u(0.40, 0.48, "h"), u(0.03, 0.05, "t")
    back_h, back_t = u(0.35, 0.55, "back_h"), u(0.025, 0.04, "back_t")
    tilt = np.deg2rad(u(0.0, 12.0, "tilt"))
    leg_w, leg_in = u(0.03, 0.05, "leg_w"), u(0.0, 0.03, "leg_in")
    col_r, disc_r, disc_t = u(0.025, 0.04, "col_r"), u(0.22, 0.30, "disc_r"), u(0.03, 0.05, "disc_t")
    arm_h, arm_w = u(0.18, 0.25, "arm_h"), u(0.04, 0.06, "arm_w")
    coin = bool(rng.random() < 0.5)
    arms = coin if armrests is None else bool(armrests)
    u.check_used("make_chair")

    pieces: list[Piece] = [(*box([-d / 2, -w / 2, h - t], [d / 2, w / 2, h]), "seat")]
    back = box([d / 2 - back_t, -w / 2, h], [d / 2, w / 2, h + back_h])
    pieces.append((*rotate_y(back, tilt, [d / 2, 0.0, h]), "backrest"))
    if base == "legs":
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx = sx * (d / 2 - leg_in - leg_w / 2)
                cy = sy * (w / 2 - leg_in - leg_w / 2)
                pieces.append((*box([cx - leg_w / 2, cy - leg_w / 2, 0.0],
                                     [cx + leg_w / 2, cy + leg_w / 2, h - t]), "leg"))
    else:
        pieces.append((*cylinder([0, 0, disc_t], [0, 0, h - t], col_r), "column"))
        pieces.append((*cylinder([0, 0, 0], [0, 0, disc_t], disc_r, sections=32), "base_disc"))
    if arms:
        for sy in (-1, 1):
            y0, y1 = sorted((sy * w / 2, sy * (w / 2 - arm_w)))
            pieces.append((*box([-d / 2 + 0.03, y0, h + arm_h - 0.03], [d / 2, y1, h + arm_h]),
                           "armrest"))
            pieces.append((*box([-d / 2 + 0.05, y0 + 0.01, h], [-d / 2 + 0.09, y1 - 0.01,
                                                                 h + arm_h - 0.03]), "armrest"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["chair"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return assemble(pieces, CHAIR_PARTS, distinctive, "chair")


def make_table(rng: np.random.Generator, base: str = "legs",
               distinctive_parts: Sequence[str] | None = None, spread: float = 0.0,
               ranges: Mapping[str, tuple[float, float]] | None = None) -> PartMesh:
    """A table: rectangular top on four legs or on a pedestal (column + disc base).

    In ``synthetic_mix`` a table has **no** class-specific part: its top is a horizontal board
    like a chair seat, its legs are chair legs, and column / disc base also occur in swivel
    chairs and lamps. Its default ``distinctive_parts`` is therefore empty.

    Args:
        rng: parameter generator (all parameters drawn whatever the base).
        base: ``"legs"`` or ``"pedestal"``.
        distinctive_parts: override of the (empty) default.
        spread, ranges: nuisance spread and named range replacements of the parameters
            (:class:`~distinct.data.synthetic.draws.ParameterDraw`); 0 and ``None`` keep the
            default ranges.

    Returns:
        A :class:`PartMesh` indexing into :data:`TABLE_PARTS`.
    """
    if base not in ("legs", "pedestal"):
        raise ValueError(f"unknown table base {base!r}; valid: 'legs', 'pedestal'")
    u = ParameterDraw(rng, spread, ranges)
    tl, tw, th, tt = u(0.9, 1.6, "tl"), u(0.6, 0.9, "tw"), u(0.70, 0.78, "th"), u(0.03, 0.05, "tt")
    leg_w, leg_in = u(0.04, 0.07, "leg_w"), u(0.02, 0.08, "leg_in")
    col_r, disc_f, disc_t = u(0.04, 0.07, "col_r"), u(0.30, 0.45, "disc_f"), u(0.03, 0.05, "disc_t")
    u.check_used("make_table")
    pieces: list[Piece] = [(*box([-tl / 2, -tw / 2, th - tt], [tl / 2, tw / 2, th]), "tabletop")]
    if base == "legs":
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx = sx * (tl / 2 - leg_in - leg_w / 2)
                cy = sy * (tw / 2 - leg_in - leg_w / 2)
                pieces.append((*box([cx - leg_w / 2, cy - leg_w / 2, 0.0],
                                     [cx + leg_w / 2, cy + leg_w / 2, th - tt]), "leg"))
    else:
        pieces.append((*cylinder([0, 0, disc_t], [0, 0, th - tt], col_r), "column"))
        pieces.append((*cylinder([0, 0, 0], [0, 0, disc_t], disc_f * min(tl, tw), sections=32),
                       "base_disc"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["table"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return assemble(pieces, TABLE_PARTS, distinctive, "table")


def make_lamp(rng: np.random.Generator,
              distinctive_parts: Sequence[str] | None = None, bulb: bool = True,
              spread: float = 0.0, ranges: Mapping[str, tuple[float, float]] | None = None) -> PartMesh:
    """A desk lamp: disc base, thin pole (part ``column``), open conical shade, spherical bulb.

    Args:
        rng: parameter generator.
        distinctive_parts: override; default = shade + bulb (class-specific in the mix).
        bulb: build the bulb (the other parts are the same either way).
        spread, ranges: nuisance spread and named range replacements of the parameters
            (:class:`~distinct.data.synthetic.draws.ParameterDraw`); 0 and ``None`` keep the
            default ranges.

    Returns:
        A :class:`PartMesh` indexing into :data:`LAMP_PARTS`.
    """
    u = ParameterDraw(rng, spread, ranges)
    base_r, base_t = u(0.08, 0.14, "base_r"), u(0.015, 0.03, "base_t")
    pole_r, pole_h = u(0.008, 0.014, "pole_r"), u(0.30, 0.60, "pole_h")
    shade_r0 = u(0.12, 0.20, "shade_r0")
    shade_r1 = shade_r0 * u(0.45, 0.75, "shade_r1")
    shade_h = u(0.12, 0.22, "shade_h")
    bulb_r = u(0.03, 0.05, "bulb_r")
    z0 = pole_h - 0.4 * shade_h
    pieces: list[Piece] = [
        (*cylinder([0, 0, 0], [0, 0, base_t], base_r, sections=32), "base_disc"),
        (*cylinder([0, 0, base_t], [0, 0, pole_h], pole_r, sections=12), "column"),
        (*loft(np.array([[0, 0, z0], [0, 0, z0 + shade_h]]), np.array([shade_r0, shade_r1]),
                sections=32, axis="z", cap_start=False, cap_end=False), "shade"),
    ]
    u.check_used("make_lamp")
    if bulb:
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=bulb_r)
        pieces.append((np.asarray(sphere.vertices) + [0.0, 0.0, pole_h + 0.8 * bulb_r],
                       np.asarray(sphere.faces, dtype=np.int64), "bulb"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["lamp"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return assemble(pieces, LAMP_PARTS, distinctive, "lamp")


def make_mug(rng: np.random.Generator,
             distinctive_parts: Sequence[str] | None = None, handle: bool = True,
             spread: float = 0.0, ranges: Mapping[str, tuple[float, float]] | None = None) -> PartMesh:
    """A mug: thick-walled cylindrical body with a bottom, and a C-shaped tube handle at +x.

    Args:
        rng: parameter generator.
        distinctive_parts: override; default = handle (the body counts as a vertical cylinder,
            a kind shared with columns and poles).
        handle: build the handle (the body is the same either way).
        spread, ranges: nuisance spread and named range replacements of the parameters
            (:class:`~distinct.data.synthetic.draws.ParameterDraw`); 0 and ``None`` keep the
            default ranges.

    Returns:
        A :class:`PartMesh` indexing into :data:`MUG_PARTS`.
    """
    u = ParameterDraw(rng, spread, ranges)
    r_out, h = u(0.04, 0.055, "r_out"), u(0.08, 0.12, "h")
    wall, bottom = u(0.004, 0.007, "wall"), u(0.006, 0.01, "bottom")
    a, b = u(0.28, 0.38, "a") * h, u(0.5, 0.9, "b") * r_out
    r_t = u(0.006, 0.01, "r_t")
    r_in = r_out - wall
    prof_c = np.array([[0, 0, 0], [0, 0, h], [0, 0, h], [0, 0, bottom]], dtype=np.float64)
    body = loft(prof_c, np.array([r_out, r_out, r_in, r_in]), sections=32, axis="z")
    th = np.linspace(-np.pi / 2, np.pi / 2, 17)
    path = np.stack([r_out - 0.5 * wall + b * np.cos(th), np.zeros_like(th),
                     0.5 * h + a * np.sin(th)], axis=1)
    u.check_used("make_mug")
    pieces: list[Piece] = [(*body, "mug_body")]
    if handle:
        pieces.append((*sweep(path, r_t, sections=12), "handle"))
    built = {p[2] for p in pieces}
    distinctive = (_present(_MIX_DISTINCTIVE["mug"], built) if distinctive_parts is None
                   else list(distinctive_parts))
    return assemble(pieces, MUG_PARTS, distinctive, "mug")
