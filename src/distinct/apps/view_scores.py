"""Cameras scored by the mean d of the samples they see (inside a target box when one is
given), best first."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from distinct.apps.cameras import Camera
from distinct.apps.raycast import visible_mask


@dataclass(eq=False)
class ViewScore:
    camera: Camera
    score: float        # mean d of the visible (target) points; NaN when none is visible
    num_visible: int
    visible: np.ndarray  # (N,) bool over all scene points


def score_views(mesh: trimesh.Trimesh, points: np.ndarray, d: np.ndarray,
                cameras: Sequence[Camera], scored: np.ndarray | None = None,
                tolerance: float | None = None, engine: str = "auto",
                memory_budget_mb: float = 256.0) -> list[ViewScore]:
    """Score each camera by the mean d of the visible points (of ``scored``, when given),
    best first; cameras that see none of them come last."""
    if tolerance is None:
        tolerance = 1e-3 * float(np.linalg.norm(mesh.extents))
    scored = np.ones(len(points), dtype=bool) if scored is None else scored
    out = []
    for cam in cameras:
        vis = visible_mask(mesh, points, cam, tolerance, engine, memory_budget_mb)
        sel = vis & scored
        out.append(ViewScore(cam, float(d[sel].mean()) if sel.any() else float("nan"),
                             int(sel.sum()), vis))
    return sorted(out, key=lambda v: -v.score if np.isfinite(v.score) else np.inf)


def target_region(points: np.ndarray, target: Sequence[float] | None
                  ) -> tuple[np.ndarray | None, np.ndarray, float]:
    """Scored-point mask, look-at point and bounding radius of the box (or the whole scene)."""
    if target is None:
        lo, hi = points.min(axis=0), points.max(axis=0)
        return None, (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)
    box = np.asarray(list(target), dtype=np.float64)
    if box.shape != (6,) or np.any(box[3:] <= box[:3]):
        raise ValueError(f"views.target must be [xmin, ymin, zmin, xmax, ymax, zmax] with "
                         f"max > min, got {list(target)}")
    inside = np.all((points >= box[:3]) & (points <= box[3:]), axis=1)
    if not inside.any():
        raise ValueError(f"views.target={list(target)} contains no point of the scene")
    return inside, (box[:3] + box[3:]) / 2, float(np.linalg.norm(box[3:] - box[:3]) / 2)
