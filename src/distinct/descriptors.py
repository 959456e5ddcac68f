"""Training-free shape descriptors: the first clustering of a collection before any training.

A run starts from a memory bank nobody trained; from random vectors the clusters find the
shape types only after a phase transition that may come late or never (docs/RESULTS.md,
"Your own collection"). A blurred occupancy grid of each shape in the collection's own frame
separates types that differ in where their material is (engines, tails, a lamp's shade from a
mug's handle) before the network has learnt anything; the network then refines that
partition instead of having to find one.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.vq import kmeans2
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree
from sklearn.decomposition import PCA

from distinct.data.unit_sphere import scale_axes_to_extent


def occupancy_grid(points: np.ndarray, resolution: int = 16, sigma: float = 0.7) -> np.ndarray:
    """Blurred occupancy histograms of clouds in the unit cube ``[-1, 1]^3``.

    Args:
        points: (S, P, 3) clouds in a shared frame (e.g. each in the unit sphere).
        resolution: cells per axis.
        sigma: Gaussian blur in cells (0: none), so a part shifted by less than a cell
            changes the descriptor a little instead of jumping to another cell.

    Returns:
        (S, resolution**3) float32, each row summing to 1 (the share of points per cell).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[-1] != 3 or pts.shape[1] == 0:
        raise ValueError(f"points must be (S, P, 3) with P >= 1, got {pts.shape}")
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    n = int(resolution)
    cells = np.clip(((pts + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
    flat = (cells[..., 0] * n + cells[..., 1]) * n + cells[..., 2]  # (S, P)
    grids = np.zeros((len(pts), n ** 3))
    np.add.at(grids, (np.arange(len(pts))[:, None], flat), 1.0)
    if sigma > 0:
        grids = gaussian_filter(grids.reshape(-1, n, n, n), sigma=(0, sigma, sigma, sigma),
                                mode="constant").reshape(len(pts), -1)
    grids /= np.maximum(grids.sum(axis=1, keepdims=True), 1e-12)
    return grids.astype(np.float32)


def occupancy_embedding(points: np.ndarray, resolution: int = 16, sigma: float = 0.7,
                        dims: int = 32, seed: int = 0) -> np.ndarray:
    """The occupancy grids' leading principal components, each row scaled to unit length.

    Returns:
        (S, min(dims, S - 1, resolution**3)) float32: the embedding a clustering method of
        :mod:`distinct.clustering` partitions (cosine geometry, like the bank of g).
    """
    grids = occupancy_grid(points, resolution, sigma).astype(np.float64)
    if len(grids) < 2:
        raise ValueError(f"a descriptor clustering needs >= 2 shapes, got {len(grids)}")
    k = max(1, min(int(dims), len(grids) - 1, grids.shape[1]))
    z = PCA(n_components=k, random_state=seed).fit_transform(grids - grids.mean(axis=0))
    z /= np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    return z.astype(np.float32)


def _align_scale(source: np.ndarray, tree: cKDTree, target: np.ndarray, iterations: int,
                 trim: float, max_scale: float) -> np.ndarray:
    """``source`` moved onto ``target`` by a per-axis scale and a translation (trimmed ICP:
    each step fits the closest ``trim`` share of the matches), so that a continuum of
    proportions aligns while a part one shape lacks stays unmatched."""
    moved = source
    for _ in range(iterations):
        dist, idx = tree.query(moved)
        keep = dist <= np.quantile(dist, trim)
        a, b = moved[keep], target[idx[keep]]
        ma, mb = a.mean(axis=0), b.mean(axis=0)
        scale = ((a - ma) * (b - mb)).sum(axis=0) / np.maximum(((a - ma) ** 2).sum(axis=0),
                                                                 1e-12)
        moved = (moved - ma) * np.clip(scale, 1.0 / max_scale, max_scale) + mb
    return moved


def _region_quantiles(values: np.ndarray, regions: np.ndarray, count: int, q: float) -> np.ndarray:
    """(count,) the ``q`` quantile of ``values`` within each region (``np.quantile``'s linear
    interpolation; 0 for an empty region), without a loop over the regions."""
    order = np.lexsort((values, regions))
    sizes = np.bincount(regions, minlength=count)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    pos = np.maximum(sizes - 1, 0) * q
    low = np.floor(pos).astype(np.int64)
    high = np.minimum(low + 1, np.maximum(sizes - 1, 0))
    ranked = values[order]
    at = np.minimum(starts + low, len(values) - 1)
    above = np.minimum(starts + high, len(values) - 1)
    return np.where(sizes > 0, ranked[at] + (pos - low) * (ranked[above] - ranked[at]), 0.0)


def _align_regions(moved: np.ndarray, regions: np.ndarray, tree: cKDTree, target: np.ndarray,
                   steps: int, trim: float, max_shift: float) -> np.ndarray:
    """Each region of ``moved`` shifted by its own translation (the mean offset to the closest
    ``trim`` share of its matches, at most ``max_shift`` a step), so that a part placed or
    proportioned a little differently (a swept wing, a taller fin) aligns while a part the
    target lacks stays unmatched."""
    count = int(regions.max()) + 1
    robust = np.bincount(regions, minlength=count) >= 5  # enough points for an offset
    for _ in range(steps):
        dist, idx = tree.query(moved)
        keep = dist <= _region_quantiles(dist, regions, count, trim)[regions]
        offsets = (target[idx] - moved) * keep[:, None]
        kept = np.maximum(np.bincount(regions, weights=keep, minlength=count), 1.0)
        shift = np.stack([np.bincount(regions, weights=offsets[:, a], minlength=count)
                          for a in range(3)], axis=1) / kept[:, None]
        norm = np.maximum(np.linalg.norm(shift, axis=1, keepdims=True), 1e-12)
        shift *= np.minimum(1.0, max_shift / norm) * robust[:, None]
        moved = moved + shift[regions]
    return moved


def aligned_part_distances(points: np.ndarray, num_points: int = 512, quantile: float = 0.98,
                           iterations: int = 6, trim: float = 0.9, max_scale: float = 1.4,
                           regions: int = 1, region_steps: int = 3, max_shift: float = 0.1,
                           target_points: int | None = None, seed: int = 0,
                           columns: np.ndarray | None = None) -> np.ndarray:
    """Pairwise distances that a part present in one shape and absent (or elsewhere) in the
    other makes large, and a continuum of proportions does not.

    Each shape of a pair is aligned onto the other by a per-axis scale and translation
    (:func:`_align_scale`, in each shape's bounding-box frame), then, with ``regions`` > 1,
    each of its ``regions`` k-means regions by its own bounded translation
    (:func:`_align_regions`: proportions of parts drawn independently of each other are not
    one global scale). The distance is the ``quantile`` of its points' distances to the
    other's nearest points, the larger of both directions. A high quantile looks at the few
    points with no counterpart (an engine is ~6 % of a plane's surface) rather than at the
    mean misfit that proportions leave.

    Args:
        points: (S, P, 3) clouds.
        num_points: points per shape aligned (drawn with ``seed``); the cost is
            O(S * L * num_points log target_points) for L columns.
        quantile: the share of nearest-neighbour distances below the distance.
        iterations, trim, max_scale: the global alignment (:func:`_align_scale`).
        regions, region_steps, max_shift: the regional alignment (:func:`_align_regions`;
            ``max_shift`` in the bounding-box frame, whose extent is 2); 1 region: none.
        target_points: points per shape aligned onto (all P when >= P; default: the same
            ``num_points``). Denser targets leave less sampling gap in the distances.
        seed: draws the points and seeds the regions.
        columns: the shapes to measure every shape against (default: all of them).

    Returns:
        (S, L) float64: the distance of every shape to each of the ``columns`` shapes
        (symmetric with a zero diagonal when ``columns`` is all of them).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[-1] != 3 or pts.shape[1] == 0:
        raise ValueError(f"points must be (S, P, 3) with P >= 1, got {pts.shape}")
    if not 0.0 < quantile <= 1.0:
        raise ValueError(f"quantile must be in (0, 1], got {quantile}")
    if int(regions) < 1:
        raise ValueError(f"regions must be >= 1, got {regions}")
    rng = np.random.default_rng(seed)
    framed = scale_axes_to_extent(pts)
    take = min(int(num_points), pts.shape[1])
    clouds = framed[:, rng.choice(pts.shape[1], take, replace=False)]
    if target_points is None:
        targets = clouds
    elif int(target_points) >= pts.shape[1]:
        targets = framed
    else:
        targets = framed[:, rng.choice(pts.shape[1], int(target_points), replace=False)]
    trees = [cKDTree(c) for c in targets]
    parts = [kmeans2(c, int(regions), seed=seed, minit="++")[1] if regions > 1 else None
             for c in clouds]
    cols = np.arange(len(clouds)) if columns is None else np.asarray(columns, dtype=np.int64)

    done: dict[tuple[int, int], float] = {}

    def one_way(i: int, j: int) -> float:
        # shape i aligned onto shape j: what i has that j lacks (each ordered pair once)
        if (i, j) not in done:
            moved = _align_scale(clouds[i], trees[j], targets[j], iterations, trim, max_scale)
            if parts[i] is not None:
                moved = _align_regions(moved, parts[i], trees[j], targets[j], region_steps,
                                       trim, max_shift)
            done[i, j] = float(np.quantile(trees[j].query(moved)[0], quantile))
        return done[i, j]

    dist = np.zeros((len(clouds), len(cols)))
    for i in range(len(clouds)):
        for c, j in enumerate(cols):
            if i != j:
                dist[i, c] = max(one_way(i, j), one_way(j, i))
    return dist


def classical_mds(distances: np.ndarray, dims: int) -> np.ndarray:
    """Torgerson's classical scaling: (S, dims) coordinates whose Euclidean distances
    approximate ``distances`` (the leading eigenvectors of the double-centred squared
    distances; negative eigenvalues are dropped)."""
    return landmark_mds(distances, np.arange(len(distances)), dims)


def landmark_mds(distances: np.ndarray, landmarks: np.ndarray, dims: int) -> np.ndarray:
    """Landmark MDS (de Silva and Tenenbaum): classical scaling of the landmarks' own
    distances, every shape placed from its distances to them.

    Args:
        distances: (S, L) distances of every shape to the L landmark shapes.
        landmarks: (L,) the landmarks' rows in ``distances``.
        dims: coordinates kept (at most L - 1; eigenvalues <= 0 are dropped).

    Returns:
        (S, dims) coordinates; the landmarks' are their classical scaling.
    """
    d2 = np.asarray(distances, dtype=np.float64) ** 2
    own = d2[np.asarray(landmarks)]
    num = len(own)
    centring = np.eye(num) - 1.0 / num
    values, vectors = np.linalg.eigh(-0.5 * centring @ own @ centring)
    order = np.argsort(-values)[:max(1, min(int(dims), num - 1))]
    values, vectors = np.maximum(values[order], 0.0), vectors[:, order]
    pseudo = vectors / np.where(values > 1e-12, np.sqrt(values), np.inf)  # (L, dims)
    return -0.5 * (d2 - own.mean(axis=0)) @ pseudo


def aligned_part_embedding(points: np.ndarray, num_points: int = 512, quantile: float = 0.98,
                           dims: int = 20, landmarks: int = 300, regions: int = 1,
                           max_shift: float = 0.1, target_points: int | None = None,
                           seed: int = 0) -> np.ndarray:
    """:func:`aligned_part_distances` as (S, dims) float32 coordinates (:func:`landmark_mds`
    on ``landmarks`` shapes drawn with ``seed``; all of them, classical scaling, for a
    collection no larger), for a clustering of :mod:`distinct.clustering` (``spectral_knn``:
    its kNN graph follows the distances' neighbourhoods). ``regions``, ``max_shift`` and
    ``target_points`` are :func:`aligned_part_distances`'."""
    if len(points) < 2:
        raise ValueError(f"a descriptor clustering needs >= 2 shapes, got {len(points)}")
    num = len(points)
    chosen = (np.arange(num) if num <= landmarks else
              np.sort(np.random.default_rng(seed).choice(num, int(landmarks), replace=False)))
    dist = aligned_part_distances(points, num_points=num_points, quantile=quantile,
                                  regions=regions, max_shift=max_shift,
                                  target_points=target_points, seed=seed, columns=chosen)
    return landmark_mds(dist, chosen, dims).astype(np.float32)
