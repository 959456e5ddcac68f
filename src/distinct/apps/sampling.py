"""Distinctiveness-guided adaptive Poisson-disk sampling (paper section 5.2).

Samples are drawn from a dense candidate set (points sampled on a mesh, or a given cloud) by
dart throwing: candidates are visited in a random order and accepted when no accepted sample
lies within their conflict distance ``scale * (r_i + r_j) / 2``. The relative disk radius of a
candidate is ``r_i = 1 - strength * d_i`` (``sampling.strength`` in [0, 1)): disks shrink,
i.e. samples crowd, where d is high; ``strength = 0`` is the conventional uniform Poisson-disk
sampler, from the same code. The scale is bisected so the throw accepts at least n samples;
any surplus is removed by repeatedly dropping the sample closest (relative to its disk) to
another, which can only increase spacing. So the result has exactly n points and every pair
satisfies ``|p_i - p_j| >= scale * (r_i + r_j) / 2``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import DictConfig
from scipy.spatial import cKDTree

from distinct.apps.io import (
    Predictor,
    load_predictor,
    load_shapes,
    predict_points,
    read_shape_points,
    save_image_row,
    write_point_ply,
)
from distinct.data.sources import resolve_path
from distinct.outputs import write_json
from distinct.rendering import figure_to_array, render_point_views

log = logging.getLogger(__name__)


def disk_radii(d: np.ndarray | None, num_points: int, strength: float) -> np.ndarray:
    """Relative disk radius per candidate: ``1 - strength * d`` (all ones when uniform)."""
    if not 0.0 <= strength < 1.0:
        raise ValueError(f"sampling.strength must be in [0, 1), got {strength}")
    if d is None or strength == 0.0:
        return np.ones(num_points)
    d = np.asarray(d, dtype=np.float64)
    if d.shape != (num_points,):
        raise ValueError(f"need one d per candidate ({num_points}), got {d.shape}")
    return 1.0 - strength * np.clip(d, 0.0, 1.0)


class _ConflictGraph:
    """Conflicts between candidates: ``q_ij = |p_i - p_j| / ((r_i + r_j) / 2) < scale``.

    Small scales (many samples) use precomputed pairs, per candidate sorted by q (CSR rows,
    grown only when a larger scale is asked for); scales beyond ``limit`` (a few samples with
    big disks, where the pair list would be quadratic) query the k-d tree per accepted sample.
    """

    def __init__(self, points: np.ndarray, radii: np.ndarray, max_pairs_per_point: int = 64
                 ) -> None:
        self.points, self.radii, self.r_max = points, radii, float(radii.max())
        self.tree = cKDTree(points)
        k = min(len(points), max_pairs_per_point + 1)
        dist, _ = self.tree.query(points, k=k)
        self.spacing = float(np.median(dist[:, 1]))  # typical candidate spacing
        self.limit = float(np.median(dist[:, -1])) / self.r_max
        self.reach = 0.0

    def _ensure(self, scale: float) -> None:
        if scale <= self.reach:
            return
        reach = min(max(scale, 1.5 * self.reach), self.limit)
        # q_ij < reach needs |p_i - p_j| < reach * (r_i + r_j) / 2 <= reach * r_max
        pairs = self.tree.query_pairs(reach * self.r_max, output_type="ndarray")
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
        q = (np.linalg.norm(self.points[i] - self.points[j], axis=1)
             / ((self.radii[i] + self.radii[j]) / 2))
        keep = q < reach
        i, j, q = i[keep], j[keep], q[keep]
        order = np.lexsort((q, i))
        self.neighbours, self.q = j[order], q[order]
        self.indptr = np.searchsorted(i[order], np.arange(len(self.points) + 1))
        self.reach = reach

    def _conflicts(self, i: int, scale: float) -> np.ndarray:
        if scale <= self.limit:
            lo, hi = self.indptr[i], self.indptr[i + 1]
            return self.neighbours[lo:lo + np.searchsorted(self.q[lo:hi], scale)]
        nbrs = np.asarray(self.tree.query_ball_point(self.points[i],
                                                     scale * (self.radii[i] + self.r_max) / 2))
        q = (np.linalg.norm(self.points[nbrs] - self.points[i], axis=1)
             / ((self.radii[nbrs] + self.radii[i]) / 2))
        return nbrs[q < scale]

    def throw(self, scale: float, order: np.ndarray) -> np.ndarray:
        """Dart throwing in ``order``: the accepted candidate indices."""
        if scale <= self.limit:
            self._ensure(scale)
        blocked = np.zeros(len(self.points), dtype=bool)
        accepted = []
        for i in order.tolist():
            if blocked[i]:
                continue
            accepted.append(i)
            blocked[self._conflicts(i, scale)] = True
        return np.asarray(accepted, dtype=np.int64)


def relative_spacing(points: np.ndarray, radii: np.ndarray) -> tuple[float, int]:
    """Smallest ``|p_i - p_j| / ((r_i + r_j) / 2)`` over pairs, and one sample attaining it."""
    if len(points) < 2:
        return float("inf"), 0
    k = min(len(points), 16)
    dist, idx = cKDTree(points).query(points, k=k)
    q = dist[:, 1:] / ((radii[:, None] + radii[idx[:, 1:]]) / 2)
    nearest = q.min(axis=1)
    worst = int(np.argmin(nearest))
    return float(nearest[worst]), worst


@dataclass
class PoissonSample:
    """Result of :func:`poisson_disk_sample`."""

    indices: np.ndarray   # (n,) indices into the candidates
    scale: float          # conflict distance of a pair = scale * (r_i + r_j) / 2
    radii: np.ndarray     # (n,) relative disk radius of each sample
    throws: int           # dart-throwing passes used by the bisection


def poisson_disk_sample(points: np.ndarray, n: int, d: np.ndarray | None = None,
                        strength: float = 0.0, seed: int = 0, iterations: int = 30
                        ) -> PoissonSample:
    """Exactly ``n`` Poisson-disk samples of (N, 3) candidates, denser where d is high.

    Args:
        points: (N, 3) dense candidates (e.g. area samples of a mesh).
        n: number of samples, 1 <= n <= N.
        d: (N,) distinctiveness in [0, 1]; ignored when ``strength`` is 0.
        strength: how much disks shrink at d = 1 (0 = uniform Poisson-disk sampling).
        seed: seeds the candidate order.
        iterations: bisection steps on the radius scale.
    """
    points = np.asarray(points, dtype=np.float64)
    num = len(points)
    if not 1 <= n <= num:
        raise ValueError(f"sampling.n={n} must be between 1 and the number of candidates {num}")
    radii = disk_radii(d, num, strength)
    order = np.random.default_rng(seed).permutation(num)
    if n == num:
        return PoissonSample(np.sort(order), 0.0, radii, 0)
    graph = _ConflictGraph(points, radii)
    # bracket: scale lo gives >= n samples, hi < n; on a surface the spacing of n samples
    # is about the candidates' spacing * sqrt(N / n)
    lo, hi, best, throws = 0.0, graph.spacing * np.sqrt(num / n), order, 0
    while True:
        accepted = graph.throw(hi, order)
        throws += 1
        if len(accepted) < n:
            break
        lo, best, hi = hi, accepted, hi * 1.5
    for _ in range(iterations):
        if len(best) == n:
            break
        mid = (lo + hi) / 2
        accepted = graph.throw(mid, order)
        throws += 1
        if len(accepted) >= n:
            lo, best = mid, accepted
        else:
            hi = mid
    best = list(best)
    while len(best) > n:  # drop the most crowded sample (only widens the spacing)
        _, worst = relative_spacing(points[best], radii[best])
        best.pop(worst)
    idx = np.sort(np.asarray(best, dtype=np.int64))
    return PoissonSample(idx, lo, radii[idx], throws)


def coverage_stats(candidates: np.ndarray, d: np.ndarray, idx: np.ndarray,
                   high: float = 0.5) -> dict[str, float]:
    """How a sample set covers its candidates.

    ``high_d_fraction``: share of samples with d > ``high`` (compare ``candidates_high_d``,
    the candidates' share); ``mean_d``: mean d of the samples; ``min_spacing``: smallest
    distance between two samples; ``covering_radius`` / ``mean_gap``: largest / mean distance
    from a candidate to its nearest sample.
    """
    samples = candidates[idx]
    gap, _ = cKDTree(samples).query(candidates)
    nn = cKDTree(samples).query(samples, k=2)[0][:, 1] if len(samples) > 1 else np.array([0.0])
    return {"n": int(len(idx)), "high_d_fraction": float((d[idx] > high).mean()),
            "candidates_high_d": float((d > high).mean()), "mean_d": float(d[idx].mean()),
            "min_spacing": float(nn.min()), "covering_radius": float(gap.max()),
            "mean_gap": float(gap.mean())}


@dataclass
class Candidates:
    """A dense candidate set in the unit sphere, its d, and the map back to input units."""

    name: str
    points: np.ndarray  # (N, 3) normalised
    d: np.ndarray       # (N,)
    centre: np.ndarray  # input = points * scale + centre
    scale: float


def load_candidates(source: str, predictor: Predictor, num_candidates: int,
                    shape: str | None = None, reduce: str | None = None, seed: int = 0
                    ) -> Candidates:
    """Candidates of a mesh/point file, or of one named shape of an HDF5 file or folder."""
    path = resolve_path(source)
    if path.is_file() and shape in (None, "") and path.suffix.lower() not in (".h5", ".hdf5"):
        raw = read_shape_points(path, num_candidates, seed)
        centre = raw.mean(axis=0)
        scale = float(np.linalg.norm(raw - centre, axis=1).max()) or 1.0
        points = ((raw - centre) / scale).astype(np.float32)
        name = path.stem
    else:
        collection = load_shapes(path, pool_size=num_candidates, seed=seed)
        if shape in (None, ""):
            i = 0
        elif shape in collection.names:
            i = collection.names.index(shape)
        else:
            raise ValueError(f"sampling.shape={shape!r} is not in {path} "
                             f"(first names: {collection.names[:5]})")
        points, name = collection.points[i], collection.names[i]
        centre, scale = np.zeros(3), 1.0
    d = predict_points(predictor, points, reduce=reduce, seed=seed)
    return Candidates(name, points, d, centre, scale)


def render_comparison(cand: Candidates, adaptive: np.ndarray, uniform: np.ndarray,
                      path: Path, view: tuple[float, float] = (20.0, -60.0)) -> Path:
    """Candidates coloured by d | adaptive samples | uniform samples, side by side."""
    panels = [(cand.points, cand.d, f"candidates ({len(cand.points)}), d", 1.0),
              (cand.points[adaptive], cand.d[adaptive], f"adaptive ({len(adaptive)})", 8.0),
              (cand.points[uniform], cand.d[uniform], f"uniform ({len(uniform)})", 8.0)]
    return save_image_row([figure_to_array(render_point_views(p, v, views=[view], title=t,
                                                              point_size=s))
                           for p, v, t, s in panels], path)


def run(cfg: DictConfig, predictor: Predictor | None = None) -> dict:
    """``app=sampling``: adaptive and uniform Poisson-disk samples of one shape."""
    sc = cfg.sampling
    if sc.input in (None, ""):
        raise ValueError("sampling.input is required: a mesh or point file, or an HDF5 file / "
                         "mesh folder with sampling.shape=<name>")
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    predictor = predictor or load_predictor(cfg)
    cand = load_candidates(str(sc.input), predictor, sc.num_candidates, sc.shape, cfg.reduce,
                           cfg.seed)
    t_predict = time.perf_counter() - t0
    results, stats = {}, {}
    for method, strength in (("adaptive", sc.strength), ("uniform", 0.0)):
        t1 = time.perf_counter()
        res = poisson_disk_sample(cand.points, int(sc.n), cand.d, strength, seed=cfg.seed)
        results[method] = res
        stats[method] = {**coverage_stats(cand.points, cand.d, res.indices, sc.high_d),
                         "scale": res.scale, "throws": res.throws,
                         "time_s": round(time.perf_counter() - t1, 3)}
    arrays = {}
    for method, res in results.items():
        pts = cand.points[res.indices] * cand.scale + cand.centre
        write_point_ply(out_dir / f"{method}.ply", pts, cand.d[res.indices])
        arrays[f"{method}_points"] = pts.astype(np.float32)
        arrays[f"{method}_d"] = cand.d[res.indices]
        arrays[f"{method}_index"] = res.indices
    np.savez_compressed(out_dir / "samples.npz", candidates=cand.points * cand.scale + cand.centre,
                        candidates_d=cand.d, strength=sc.strength, **arrays)
    if sc.render:
        render_comparison(cand, results["adaptive"].indices, results["uniform"].indices,
                          out_dir / "comparison.png")
    summary = {"app": "sampling", "shape": cand.name, "n": int(sc.n), "strength": sc.strength,
               "num_candidates": len(cand.points), "predict_time_s": round(t_predict, 2),
               "stats": stats, "wall_time_s": round(time.perf_counter() - t0, 2)}
    write_json(out_dir / "summary.json", summary)
    for method, s in stats.items():
        log.info("%-8s n=%d  high-d share %.2f (candidates %.2f)  mean d %.3f  "
                 "min spacing %.4f  covering radius %.4f", method, s["n"], s["high_d_fraction"],
                 s["candidates_high_d"], s["mean_d"], s["min_spacing"], s["covering_radius"])
    log.info("results: %s", out_dir)
    return summary

