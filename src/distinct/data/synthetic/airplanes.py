"""Procedural airliners (the ``airplanes``, ``airplanes_two`` and ``tails`` families)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .draws import ParameterDraw
from .primitives import PartMesh, Piece, assemble, box, hexa, loft, mirror_y

__all__ = ["AIRPLANE_PARTS", "AIRPLANE_VARIANTS", "make_airplane"]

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

AIRPLANE_VARIANTS: tuple[str, ...] = ("four_engine", "two_engine", "tail_engine", "no_engine")
_DEFAULT_TAIL = {"four_engine": "low", "two_engine": "low", "tail_engine": "t", "no_engine": "low"}


def _lerp(a: float | np.ndarray, b: float | np.ndarray, t: float) -> float | np.ndarray:
    return a + (b - a) * t


def _default_airplane_distinctive(variant: str, tail: str) -> list[str]:
    """Distinctive parts of an airplane against its natural partner type.

    four_engine <-> tail_engine (``airplanes``: engines, plus the horizontal tail when the two
    tails differ), two_engine with a low tail <-> four_engine (``airplanes_two``: none),
    two_engine with a T-tail <-> two_engine with a low tail (``tails``: horizontal tail).
    """
    if variant == "no_engine":
        return []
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
    spread: float = 0.0,
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> PartMesh:
    """A procedural airliner: fuselage, two wings, vertical fin, horizontal tail and engines.

    Every random parameter (also those of parts the variant does not build) is drawn in the
    same order for every variant, so planes built from identically seeded generators share
    bit-identical fuselage, wings, fin and horizontal-tail size, and the two-engine type's
    engines are exactly the four-engine type's inner engines.

    Args:
        variant: ``"four_engine"`` (4 under-wing nacelles with pylons), ``"two_engine"`` (the
            inner pair only) or ``"tail_engine"`` (no wing engines, 2 engines on the rear
            fuselage sides) or ``"no_engine"`` (a glider: no engines).
        rng: the generator all parameters are drawn from.
        tail: ``"low"`` (horizontal stabiliser on the rear fuselage) or ``"t"`` (on top of the
            fin); ``None`` = the variant's default (low for four/two engine, T for tail engine).
        distinctive_parts: override of the ground-truth distinctive parts; by default the parts
            that differ from the variant's natural partner (see :mod:`distinct.data.synthetic`).
        spread: every proportion (also the length, otherwise 1) drawn over at least +-spread
            of its mean (:class:`ParameterDraw`); 0 keeps the default ranges.
        ranges: replaced ranges by parameter name (``wing_sweep`` in degrees, ...).

    Returns:
        A :class:`PartMesh` indexing into :data:`AIRPLANE_PARTS`; length ~1 along +x, z up.
    """
    if variant not in AIRPLANE_VARIANTS:
        raise ValueError(f"unknown airplane variant {variant!r}; valid: {list(AIRPLANE_VARIANTS)}")
    tail = _DEFAULT_TAIL[variant] if tail is None else tail
    if tail not in ("low", "t"):
        raise ValueError(f"unknown tail {tail!r}; valid: 'low', 't'")
    u = ParameterDraw(rng, spread, ranges)
    # ---- shared parameters, always drawn in this order --------------------------------------
    fus_r = u(0.045, 0.065, "fus_r")
    nose_len = u(0.12, 0.18, "nose_len")
    tail_len = u(0.26, 0.34, "tail_len")
    tail_end_r = fus_r * u(0.12, 0.22, "tail_end_r")
    nose_drop = fus_r * u(0.1, 0.3, "nose_drop")
    wing_half_span = u(0.42, 0.52, "wing_half_span")
    wing_root_chord = u(0.16, 0.22, "wing_root_chord")
    wing_taper = u(0.25, 0.4, "wing_taper")
    wing_sweep = np.deg2rad(u(22.0, 35.0, "wing_sweep"))
    wing_dihedral = np.deg2rad(u(3.0, 7.0, "wing_dihedral"))
    wing_x = u(0.33, 0.40, "wing_x")
    wing_thick = u(0.09, 0.13, "wing_thick")
    fin_root_chord = u(0.14, 0.20, "fin_root_chord")
    fin_height = u(0.12, 0.17, "fin_height")
    fin_taper = u(0.55, 0.8, "fin_taper")
    fin_sweep = np.deg2rad(u(30.0, 45.0, "fin_sweep"))
    fin_gap = u(0.005, 0.03, "fin_gap")
    ht_half_span = u(0.15, 0.20, "ht_half_span")
    ht_root_chord = u(0.08, 0.12, "ht_root_chord")
    ht_taper = u(0.4, 0.6, "ht_taper")
    ht_sweep = np.deg2rad(u(25.0, 35.0, "ht_sweep"))
    ht_dihedral = np.deg2rad(u(0.0, 5.0, "ht_dihedral"))
    ht_low_gap = u(0.0, 0.025, "ht_low_gap")
    ht_t_shift = u(0.0, 0.3, "ht_t_shift")
    eng_r = u(0.022, 0.03, "eng_r")
    eng_len = u(0.10, 0.14, "eng_len")
    eng_gap = u(0.3, 0.6, "eng_gap")
    eng_inner = u(0.26, 0.36, "eng_inner")
    eng_outer = u(0.58, 0.70, "eng_outer")
    rear_r = u(0.024, 0.032, "rear_r")
    rear_len = u(0.11, 0.15, "rear_len")
    rear_x = u(0.0, 0.06, "rear_x")
    rear_gap = u(0.4, 0.8, "rear_gap")
    length = u(1.0, 1.0, "length") if u.widens else 1.0
    u.check_used("make_airplane")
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
    pieces: list[Piece] = [(*loft(centers, prof[:, 0], sections=20, axis="x"), "fuselage")]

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
        return hexa(corners)

    wing_z = -0.45 * fus_r
    wing_root_y = 0.85 * fus_r
    wing = lifting_surface(np.array([wing_x, wing_root_y, wing_z]), wing_root_chord,
                           wing_half_span - wing_root_y, wing_taper, wing_sweep, wing_dihedral,
                           wing_thick)
    right = slab(wing)
    pieces += [(*right, "wing"), (*mirror_y(right), "wing")]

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
    pieces.append((*hexa(corners), "vertical_tail"))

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
    pieces += [(*right, "horizontal_tail"), (*mirror_y(right), "horizontal_tail")]

    # ---- engines -----------------------------------------------------------------------------
    def nacelle(front: np.ndarray, radius: float, nac_len: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.array([0.0, 0.12, 0.6, 1.0])
        c = front + np.outer(t * nac_len, [1.0, 0.0, 0.0])
        return loft(c, radius * np.array([0.9, 1.0, 1.0, 0.65]), sections=16, axis="x")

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
        pylon = box([x0, le[1] - py, zc + 0.7 * eng_r], [x1, le[1] + py, bottom + 0.4 * thick])
        return [nacelle(front, eng_r, eng_len), pylon]

    def add_pair(parts: list[tuple[np.ndarray, np.ndarray]], name: str) -> None:
        for p in parts:
            pieces.append((*p, name))
        for p in parts:
            pieces.append((*mirror_y(p), name))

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
        pylon = box([x0 + 0.3 * rear_len, 0.5 * r_loc, zc - pt],
                     [x0 + 0.8 * rear_len, yc - 0.7 * rear_r, zc + pt])
        add_pair([nacelle(front, rear_r, rear_len), pylon], "rear_engine")

    if distinctive_parts is None:
        distinctive = _default_airplane_distinctive(variant, tail)
    else:
        distinctive = list(distinctive_parts)
    shape_type = variant if tail == _DEFAULT_TAIL[variant] else f"{variant}_{tail}_tail"
    return assemble(pieces, AIRPLANE_PARTS, distinctive, shape_type)
