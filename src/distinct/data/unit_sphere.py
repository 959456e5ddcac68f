"""The unit-sphere frame every shape is normalised into (PointNet ModelNet h5 convention), and
the per-axis scaling a run may add on top of it (``data.scale_axes``)."""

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



def scale_axes_to_extent(points: np.ndarray) -> np.ndarray:
    """(..., P, 3) clouds centred on their bounding box and scaled per axis to a half extent
    of 1 (each cloud independently; an axis along which a cloud is flat is left unscaled;
    float dtypes kept). ``data.scale_axes``: overall proportions (length against span against
    height) are factored out, so a folder whose largest variation is its shapes' proportions
    is clustered by what else tells them apart."""
    pts = np.asarray(points)
    work = pts.astype(np.float64)
    lo, hi = work.min(axis=-2, keepdims=True), work.max(axis=-2, keepdims=True)
    half = (hi - lo) / 2
    work = (work - (hi + lo) / 2) / np.where(half > 1e-9, half, 1.0)
    return work.astype(pts.dtype if np.issubdtype(pts.dtype, np.floating) else np.float32)
