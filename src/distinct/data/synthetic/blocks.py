"""Blocks with a knob and a handle: the primitive shapes of the type benchmark
(:mod:`distinct.data.synthetic.benchmark`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .draws import ParameterDraw
from .primitives import PartMesh, Piece, assemble, box, cylinder, sweep

__all__ = ["BLOCK_PARTS", "make_block"]

BLOCK_PARTS: list[str] = ["block", "knob", "handle"]
"""Part list of every block (absent parts have no faces)."""

_KNOB_PLACES = ("none", "top", "side")
_KNOB_SHAPES = ("round", "square")


def make_block(rng: np.random.Generator, knob: str = "top", knob_shape: str = "round",
               handle: bool = False, distinctive_parts: Sequence[str] | None = None,
               spread: float = 0.0,
               ranges: Mapping[str, tuple[float, float]] | None = None) -> PartMesh:
    """A box on the ground with an optional knob (on top or on the +x face) and an optional
    arched handle over the top along y.

    All parameters are drawn for every call in the same order, so the options do not change
    the other parts of identically seeded blocks.

    Args:
        rng: parameter generator.
        knob: ``"none"``, ``"top"`` (standing on the top face, off centre along x) or
            ``"side"`` (sticking out of the +x face).
        knob_shape: ``"round"`` (cylinder) or ``"square"`` (box of the same width).
        handle: build the handle.
        distinctive_parts: the ground-truth parts; default: the knob and handle when built.
        spread, ranges: nuisance spread and named range replacements of the parameters
            (:class:`~distinct.data.synthetic.draws.ParameterDraw`).

    Returns:
        A :class:`PartMesh` indexing into :data:`BLOCK_PARTS`.
    """
    if knob not in _KNOB_PLACES:
        raise ValueError(f"unknown knob {knob!r}; valid: {list(_KNOB_PLACES)}")
    if knob_shape not in _KNOB_SHAPES:
        raise ValueError(f"unknown knob_shape {knob_shape!r}; valid: {list(_KNOB_SHAPES)}")
    u = ParameterDraw(rng, spread, ranges)
    length, width, height = u(0.8, 1.0, "length"), u(0.5, 0.7, "width"), u(0.25, 0.4, "height")
    knob_r, knob_h = u(0.05, 0.07, "knob_radius"), u(0.10, 0.16, "knob_height")
    knob_x = u(0.15, 0.3, "knob_offset")
    handle_r, handle_h = u(0.015, 0.025, "handle_radius"), u(0.12, 0.2, "handle_height")
    handle_w = u(0.5, 0.7, "handle_span")
    u.check_used("make_block")

    pieces: list[Piece] = [
        (*box([-length / 2, -width / 2, 0.0], [length / 2, width / 2, height]), "block")]
    if knob == "top":
        base, tip = np.array([-knob_x * length, 0.0, height]), np.array([0.0, 0.0, knob_h])
    else:
        base, tip = np.array([length / 2, 0.0, 0.5 * height]), np.array([knob_h, 0.0, 0.0])
    if knob != "none":
        if knob_shape == "round":
            pieces.append((*cylinder(base, base + tip, knob_r, sections=20), "knob"))
        else:
            half = np.where(tip != 0.0, 0.0, knob_r)
            pieces.append((*box(base - half, base + tip + half), "knob"))
    if handle:
        th = np.linspace(0.0, np.pi, 17)
        y = 0.5 * handle_w * width
        path = np.stack([np.full_like(th, 0.25 * length), -y * np.cos(th),
                         height + handle_h * np.sin(th)], axis=1)
        pieces.append((*sweep(path, handle_r, sections=12, ref=(1.0, 0.0, 0.0)), "handle"))
    built = {p[2] for p in pieces}
    distinctive = ([p for p in ("knob", "handle") if p in built] if distinctive_parts is None
                   else list(distinctive_parts))
    return assemble(pieces, BLOCK_PARTS, distinctive, "block")
