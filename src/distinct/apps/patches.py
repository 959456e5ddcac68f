"""Per-point d of a scene from patches: spherical crops the size of a trained object,
centred by farthest point sampling so every sample lies well inside some patch, each
normalised into the unit sphere and predicted, merged where patches overlap."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from distinct.apps.io import Predictor
from distinct.data.unit_sphere import normalize_unit_sphere
from distinct.scoring import merged_d


def farthest_centres(points: np.ndarray, max_gap: float, seed: int = 0) -> np.ndarray:
    """Farthest point sampling until every point is within ``max_gap`` of a centre."""
    rng = np.random.default_rng(seed)
    centres = [int(rng.integers(len(points)))]
    gap = np.linalg.norm(points - points[centres[0]], axis=1)
    while gap.max() > max_gap:
        nxt = int(np.argmax(gap))
        centres.append(nxt)
        gap = np.minimum(gap, np.linalg.norm(points - points[nxt], axis=1))
    return points[centres]


@dataclass
class SceneDistinctiveness:
    """Merged per-point d of a scene and the patches it came from."""

    points: np.ndarray    # (N, 3) scene samples
    d: np.ndarray         # (N,) mean d over the patches containing the point
    coverage: np.ndarray  # (N,) how many patches contain the point
    centres: np.ndarray   # (P, 3) patch centres


def predict_scene(points: np.ndarray, predictor: Predictor, patch_diameter: float,
                  points_per_patch: int = 2048, cover: float = 0.6, reduce: str = "max",
                  batch_size: int = 16, seed: int = 0, scene_normalize: bool = True
                  ) -> SceneDistinctiveness:
    """Patch-wise d of scene samples, averaged where patches overlap (see the module docstring).

    ``cover`` < 1: every sample is within ``cover * radius`` of some patch centre, so it lies
    inside at least one patch and patches overlap. ``scene_normalize``: average the raw
    network scores and min-max normalise once over the scene, instead of averaging d
    normalised per patch (which stretches every patch, even a bare floor, to [0, 1]).
    """
    if patch_diameter <= 0 or not 0 < cover < 1:
        raise ValueError(f"views.patch_diameter must be > 0 and views.patch_cover in (0, 1), "
                         f"got {patch_diameter}, {cover}")
    radius = patch_diameter / 2
    centres = farthest_centres(points, cover * radius, seed)
    tree = cKDTree(points)
    rng = np.random.default_rng(seed)
    members = tree.query_ball_point(centres, radius)
    chosen = [np.asarray(m)[rng.choice(len(m), points_per_patch, replace=len(m) < points_per_patch)]
              for m in members]
    clouds = normalize_unit_sphere(points[np.stack(chosen)]).astype(np.float32)
    out = predictor.predict_batch(clouds, reduce=reduce, batch_size=batch_size)
    patch_d = out["raw"] if scene_normalize else out["d"]
    members = [np.asarray(m) for m in members]
    # every member of a patch takes the score of its nearest scored sample
    values = [dd[cKDTree(points[sel]).query(points[m])[1]]
              for m, sel, dd in zip(members, chosen, patch_d, strict=True)]
    d, count = merged_d(values, members, len(points), normalize=scene_normalize)
    return SceneDistinctiveness(points, d, count, centres)
