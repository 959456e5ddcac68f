"""How good a per-point importance map is on shapes without labels: is it stable under
resampling and rotation, and does it mark regions rather than single points?

- **seed stability**: each shape's pool is split at random into two disjoint halves, two
  independent samplings of the same surface; each half is scored on its own, the second
  half's scores are carried to the first half's points (nearest neighbour) and the
  per-shape Spearman correlation of the two is averaged over shapes;
- **rotation stability**: the first half is scored again after a random rotation about the
  up axis (the same points): mean per-shape Spearman with the unrotated scores;
- **peak fraction**: the fraction of points with d > 0.5 (near 0: single-point spikes).

``score(points, seed) -> (S, N)`` is any scorer: an importance provider
(:class:`~distinct.evaluation.importance.ImportanceProvider`) or
:class:`~distinct.scoring.Scorer`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import rankdata

from distinct.distinctiveness import rotation_about_axis
from distinct.scoring import normalize_d

ScoreFn = Callable[[np.ndarray, int], np.ndarray]


def rowwise_spearman(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(S,) Spearman correlation of each row of ``a`` with the same row of ``b`` (S, N);
    a constant row gives 0."""
    ra = rankdata(np.asarray(a, np.float64), axis=1)
    rb = rankdata(np.asarray(b, np.float64), axis=1)
    ra -= ra.mean(1, keepdims=True)
    rb -= rb.mean(1, keepdims=True)
    den = np.sqrt((ra**2).sum(1) * (rb**2).sum(1))
    return np.where(den > 0, (ra * rb).sum(1) / np.where(den > 0, den, 1), 0.0)


def split_halves(num_shapes: int, pool_size: int, seed: int = 0) -> np.ndarray:
    """(2, S, P // 2) indices of two disjoint random halves of each of S pools of P points."""
    order = np.argsort(np.random.default_rng(seed).random((num_shapes, pool_size)), axis=1)
    half = pool_size // 2
    return np.stack([order[:, :half], order[:, half:2 * half]])


def _carry(source: np.ndarray, values: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(S, M) values of each target point's nearest source point."""
    return np.stack([values[i][cKDTree(source[i]).query(target[i])[1]]
                     for i in range(len(target))])


def rotation_stability(score: ScoreFn, points: np.ndarray, up_axis: int = 2, seed: int = 0,
                       reference: np.ndarray | None = None) -> np.ndarray:
    """(S,) Spearman of the scores of each shape and of its copy rotated by a random angle
    about ``up_axis`` (``reference``: the unrotated scores when already known)."""
    points = np.asarray(points, dtype=np.float32)
    angles = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(points))
    rotated = np.stack([p @ rotation_about_axis(a, up_axis).T.astype(np.float32)
                        for p, a in zip(points, angles, strict=True)])
    base = score(points, seed) if reference is None else reference
    return rowwise_spearman(base, score(rotated, seed))


def peak_fraction(d: np.ndarray, threshold: float = 0.5) -> float:
    """Fraction of points whose per-shape min-max normalised score exceeds ``threshold``."""
    return float((normalize_d(np.asarray(d, np.float64)) > threshold).mean())


def quality_row(score: ScoreFn, pools: np.ndarray, up_axis: int = 2, seed: int = 0,
                ) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    """The label-free quality measures of one scorer on (S, P, 3) pools.

    Returns ``(row, first, d)``: ``row`` has ``seed_stability``, ``rotation_stability``
    (means over shapes) and ``peak_fraction``; ``first`` (S, P // 2) are the pool indices
    of the first halves and ``d`` their scores (for masks or pictures).
    """
    pools = np.asarray(pools, dtype=np.float32)
    halves = split_halves(len(pools), pools.shape[1], seed)
    a, b = (np.take_along_axis(pools, h[..., None], axis=1) for h in halves)
    d_a, d_b = score(a, seed), score(b, seed + 1)
    row = {"seed_stability": float(rowwise_spearman(d_a, _carry(b, d_b, a)).mean()),
           "rotation_stability": float(rotation_stability(score, a, up_axis, seed,
                                                          reference=d_a).mean()),
           "peak_fraction": peak_fraction(d_a)}
    return row, halves[0], d_a


def mesh_seed_stability(predict: Callable[[object, int], np.ndarray], meshes: list,
                        seeds: tuple[int, int] = (0, 1000)) -> np.ndarray:
    """(M,) Spearman of the per-vertex d of each mesh between two predictions that sample
    its surface with different seeds (``predict(mesh, seed) -> (V,)``, e.g.
    ``lambda m, s: detector.predict(m, seed=s).vertex_d``): what a user sees when running
    ``predict.py`` twice with another ``predict.seed``."""
    return np.array([rowwise_spearman(predict(m, seeds[0])[None], predict(m, seeds[1])[None])[0]
                     for m in meshes])
