"""The frames shapes are normalised into: the unit sphere (PointNet ModelNet h5 convention),
and optionally the unit box on top of it (``data.frame``)."""

from __future__ import annotations

import numpy as np


def unit_sphere_transform(points: np.ndarray) -> tuple[np.ndarray, float]:
    """``(centre, scale)`` such that ``(points - centre) / scale`` lies in the unit sphere.

    The centre is the mean and the scale the largest distance from it (1 for a single point),
    so ``normalized * scale + centre`` maps network coordinates back to the input's.
    """
    centre = points.mean(axis=0)
    scale = float(np.linalg.norm(points - centre, axis=1).max())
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


FRAMES = ("unit_sphere", "box")
"""``unit_sphere``: every shape in the unit sphere, its proportions kept. ``box``: then each axis
scaled so the shape spans [-1, 1] along it: overall proportions (length against span against
height) are factored out, so a folder whose largest variation is its shapes' proportions is
clustered by what else tells them apart."""


def check_frame(frame: str, key: str = "data.frame") -> str:
    """``frame`` if it is one of :data:`FRAMES`, else a one-line error naming ``key``."""
    if frame not in FRAMES:
        raise ValueError(f"{key} must be one of {', '.join(FRAMES)}, got {frame!r}")
    return frame


def to_frame(points: np.ndarray, frame: str) -> np.ndarray:
    """(..., P, 3) unit-sphere clouds in ``frame`` (each cloud independently; float32 kept).

    ``box``: centred on its bounding box and scaled per axis to a half extent of 1 (an axis
    along which the cloud is flat is left unscaled)."""
    check_frame(frame)
    pts = np.asarray(points)
    if frame == "unit_sphere":
        return pts
    work = pts.astype(np.float64)
    lo, hi = work.min(axis=-2, keepdims=True), work.max(axis=-2, keepdims=True)
    half = (hi - lo) / 2
    work = (work - (hi + lo) / 2) / np.where(half > 1e-9, half, 1.0)
    return work.astype(pts.dtype if np.issubdtype(pts.dtype, np.floating) else np.float32)
