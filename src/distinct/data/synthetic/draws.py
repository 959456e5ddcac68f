"""How a builder draws its shape parameters: :class:`ParameterDraw`, a ``uniform(lo, hi)`` that
can widen every range to a nuisance spread and replace named ranges (a type defined by the
value of a continuous parameter, e.g. a straight vs a swept wing)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["ParameterDraw"]


class ParameterDraw:
    """``draw(lo, hi, name=None)``: one uniform draw per call, in call order.

    With ``spread = 0`` and no ``ranges`` a call is exactly ``rng.uniform(lo, hi)``, so the
    builders' default shapes are unchanged. With ``spread = s`` every range is widened to at
    least ``mean * (1 +- s)`` (ranges already wider keep their width), so each proportion
    varies independently over at least +-s of its mean. ``ranges[name] = (lo, hi)`` replaces
    the range of the call with that ``name`` before widening; a name in ``ranges`` that no
    call uses is an error (:meth:`check_used`).

    Args:
        rng: the generator every draw comes from.
        spread: relative half-width every range is widened to, in [0, 1).
        ranges: named range replacements.
    """

    def __init__(self, rng: np.random.Generator, spread: float = 0.0,
                 ranges: Mapping[str, tuple[float, float]] | None = None) -> None:
        if not 0.0 <= float(spread) < 1.0:
            raise ValueError(f"spread must be in [0, 1), got {spread}")
        self.rng = rng
        self.spread = float(spread)
        self.ranges = {str(k): (float(v[0]), float(v[1])) for k, v in (ranges or {}).items()}
        self.used: set[str] = set()

    @property
    def widens(self) -> bool:
        """Whether draws can differ from the builder's own ranges."""
        return self.spread > 0.0 or bool(self.ranges)

    def __call__(self, lo: float, hi: float, name: str | None = None) -> float:
        if name is not None and name in self.ranges:
            lo, hi = self.ranges[name]
            self.used.add(name)
        if self.spread > 0.0:
            mid = 0.5 * (lo + hi)
            half = max(0.5 * (hi - lo), self.spread * abs(mid))
            lo, hi = mid - half, mid + half
        return float(self.rng.uniform(lo, hi))

    def check_used(self, builder: str) -> None:
        """Raise when a replaced range names no parameter of ``builder``."""
        unused = sorted(set(self.ranges) - self.used)
        if unused:
            raise ValueError(f"{builder}: unknown parameter range(s) {unused}")
