"""FNE / FPE / WME between detected point sets (paper 4.4 and 4.7, after Dutagaci et al. 2012).

Given a tested set Q and a reference ("ground truth") set Q^ on the same shape, a reference
point q^ is *covered* when some q in Q lies within ``r * D`` of it (D = the shape's
bounding-sphere diameter) and q is not closer to any other point of Q^. Each q is thus
matched to its nearest reference point only (one-to-one; at an exact distance tie to one
of them), so every covered q^ has its own q. With N_c covered points:

    FNE = 1 - N_c / |Q^|        FPE = 1 - N_c / |Q|
    WME = 1 - sum_k N_c,k / sum_k |Q^_k|   (several references k, e.g. annotators)

At r = 0 a reference point is covered only by a tested point at exactly its position.
Undefined ratios (an empty set) are NaN.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def bounding_sphere_diameter(points: np.ndarray) -> float:
    """Diameter of the sphere around the centroid that encloses the shape (2 x max radius)."""
    points = np.asarray(points, dtype=np.float64)
    return float(2.0 * np.linalg.norm(points - points.mean(0), axis=1).max())


def covered_count(tested: np.ndarray, reference: np.ndarray, tolerance: float) -> int:
    """N_c: reference points covered one-to-one by tested points within ``tolerance``."""
    tested = np.asarray(tested, dtype=np.float64).reshape(-1, 3)
    reference = np.asarray(reference, dtype=np.float64).reshape(-1, 3)
    if len(tested) == 0 or len(reference) == 0:
        return 0
    # each tested point is matched to one nearest reference point only (one-to-one)
    dist, nearest = cKDTree(reference).query(tested, k=1)
    return int(len(np.unique(nearest[dist <= tolerance])))


def _ratio_error(covered: int, total: int) -> float:
    return 1.0 - covered / total if total > 0 else float("nan")


def fne_fpe(tested: np.ndarray, reference: np.ndarray, radius: float,
            diameter: float) -> tuple[float, float]:
    """(FNE, FPE) of the tested points against the reference points of one shape.

    Args:
        tested, reference: (|Q|, 3) and (|Q^|, 3) points.
        radius: the tolerance ratio r (>= 0).
        diameter: the shape's bounding-sphere diameter D.
    """
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    n_c = covered_count(tested, reference, radius * diameter)
    return _ratio_error(n_c, len(reference)), _ratio_error(n_c, len(tested))


def weighted_miss_error(tested: np.ndarray, references: list[np.ndarray], radius: float,
                        diameter: float) -> float:
    """WME of one tested set against several reference sets (annotators) of one shape."""
    covered = sum(covered_count(tested, ref, radius * diameter) for ref in references)
    return _ratio_error(covered, sum(len(np.reshape(ref, (-1, 3))) for ref in references))


def detector_fne_fpe(points: np.ndarray, tested: np.ndarray, reference: np.ndarray,
                     radii: list[float], threshold: float) -> dict[str, np.ndarray]:
    """FNE and FPE per shape and radius of two per-point scores on the same clouds.

    Q = points with ``tested > threshold``, Q^ = points with ``reference > threshold``.

    Args:
        points: (S, N, 3); tested, reference: (S, N) scores (e.g. d of two detectors).
    Returns:
        ``fne``, ``fpe``: (S, len(radii)); ``tested_size``, ``reference_size``: (S,).
    """
    num_shapes = len(points)
    fne = np.full((num_shapes, len(radii)), np.nan)
    fpe = np.full((num_shapes, len(radii)), np.nan)
    for s in range(num_shapes):
        q, q_ref = points[s][tested[s] > threshold], points[s][reference[s] > threshold]
        diameter = bounding_sphere_diameter(points[s])
        for i, r in enumerate(radii):
            fne[s, i], fpe[s, i] = fne_fpe(q, q_ref, float(r), diameter)
    return {"fne": fne, "fpe": fpe, "tested_size": (tested > threshold).sum(1),
            "reference_size": (reference > threshold).sum(1)}
