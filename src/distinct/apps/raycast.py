"""Visibility of scene samples from a camera: inside the field of view and not occluded.

Two ray engines (``views.ray_engine``): trimesh's Embree caster when ``embreex`` is
installed, else exact ray-triangle tests on candidates from an image-space grid, in chunks
of ``views.memory_budget_mb`` (trimesh's own fallback caster builds every ray's candidates
at once, so its memory grows with the scene and the number of rays).
"""

from __future__ import annotations

import numpy as np
import trimesh

from distinct.apps.cameras import Camera, camera_basis
from distinct.memory_guard import check_allocation

RAY_ENGINES = ("auto", "embree", "numpy")
# bytes of float64 temporaries per (ray, triangle) candidate pair in occluded_rays (~260
# counting numpy's intermediates; rounded up so a chunk stays inside its budget)
PAIR_BYTES = 320


def has_embree() -> bool:
    """Whether trimesh ray casts with Embree (``pip install -e ".[embree]"``)."""
    return bool(getattr(trimesh.ray, "has_embree", False))


def resolve_ray_engine(engine: str) -> str:
    """``auto`` -> ``embree`` when installed, else ``numpy`` (:func:`occluded_rays`)."""
    if engine not in RAY_ENGINES:
        raise ValueError(f"views.ray_engine must be one of {RAY_ENGINES}, got {engine!r}")
    if engine == "auto":
        return "embree" if has_embree() else "numpy"
    if engine == "embree" and not has_embree():
        raise ValueError("views.ray_engine=embree needs embreex: pip install -e \".[embree]\" "
                         "(or views.ray_engine=numpy)")
    return engine


def _grid_incidences(umin, umax, vmin, vmax, lo, cell, size):
    """(triangle, cell) pairs of the triangles' image boxes on a size x size grid."""
    ix0 = np.clip(((umin - lo[0]) // cell[0]).astype(np.int64), 0, size - 1)
    ix1 = np.clip(((umax - lo[0]) // cell[0]).astype(np.int64), 0, size - 1)
    iy0 = np.clip(((vmin - lo[1]) // cell[1]).astype(np.int64), 0, size - 1)
    iy1 = np.clip(((vmax - lo[1]) // cell[1]).astype(np.int64), 0, size - 1)
    nx = ix1 - ix0 + 1
    counts = nx * (iy1 - iy0 + 1)
    return ix0, iy0, nx, counts


def occluded_rays(triangles: np.ndarray, camera: Camera, dirs: np.ndarray, max_t: np.ndarray,
                  memory_budget_mb: float = 256.0) -> np.ndarray:
    """(R,) bool: whether the ray from the eye along ``dirs[i]`` (unit, inside the field of
    view) hits a triangle at a distance in (0, ``max_t[i]``).

    Exact ray-triangle tests (Moeller-Trumbore, float64) on candidates from an image-space
    grid: a triangle in front of the camera can only be hit by the rays through its projected
    bounding box, so each ray is tested against the triangles binned into its cell (and the
    few that cross the camera plane, which do not project). Candidate pairs are processed
    ``memory_budget_mb`` at a time, so memory is bounded whatever the scene; trimesh's
    fallback engine instead builds every ray's candidates at once.
    """
    num_rays = len(dirs)
    hit_any = np.zeros(num_rays, dtype=bool)
    if num_rays == 0 or len(triangles) == 0:
        return hit_any
    budget = float(memory_budget_mb) * (1 << 20)
    max_pairs = max(1, int(budget // PAIR_BYTES))
    forward, right, up = camera_basis(camera)
    tan_half = np.tan(np.radians(camera.fov_deg) / 2)
    rel = np.asarray(triangles, dtype=np.float64) - camera.eye  # (T, 3, 3), eye at the origin
    depth = rel @ forward
    scale = float(np.abs(rel).max())
    front = depth.max(axis=1) > 0  # wholly behind the eye: no forward ray reaches it
    wide = front & (depth.min(axis=1) <= 1e-9 * scale)  # crosses the camera plane
    proj = np.flatnonzero(front & ~wide)
    wide = np.flatnonzero(wide)
    ray_z = dirs @ forward
    pu = (dirs @ right) / (ray_z * tan_half)
    pv = (dirs @ up) / (ray_z * tan_half)
    zz = depth[proj]
    tu = (rel[proj] @ right) / (zz * tan_half)
    tv = (rel[proj] @ up) / (zz * tan_half)
    umin, umax, vmin, vmax = tu.min(1), tu.max(1), tv.min(1), tv.max(1)
    lo = np.array([pu.min(), pv.min()])
    hi = np.array([pu.max(), pv.max()])
    keep = (umax >= lo[0]) & (umin <= hi[0]) & (vmax >= lo[1]) & (vmin <= hi[1])
    proj, umin, umax, vmin, vmax = proj[keep], umin[keep], umax[keep], vmin[keep], vmax[keep]
    # ~4 rays per cell; a coarser grid when the boxes' cell incidences would not fit
    size = int(np.clip(np.sqrt(num_rays / 4.0), 1, 512))
    while True:
        cell = np.maximum((hi - lo) / size, 1e-12)
        ix0, iy0, nx, counts = _grid_incidences(umin, umax, vmin, vmax, lo, cell, size)
        if size == 1 or counts.sum() * 40 <= budget:
            break
        size = max(1, size // 2)
    total = int(counts.sum())
    check_allocation(total * 40.0, f"views visibility: {len(proj)} triangles' image cells",
                     "raise views.memory_budget_mb or simplify the scene mesh", budget)
    owner = np.repeat(np.arange(len(proj)), counts)
    local = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = ix0[owner] + local % nx[owner]
    cy = iy0[owner] + local // nx[owner]
    del local
    cell_id = cy * size + cx
    order = np.argsort(cell_id, kind="stable")
    cell_tris = proj[owner[order]]
    cell_start = np.concatenate([[0], np.cumsum(np.bincount(cell_id, minlength=size * size))])
    del owner, cx, cy, cell_id, order
    rcx = np.clip(((pu - lo[0]) // cell[0]).astype(np.int64), 0, size - 1)
    rcy = np.clip(((pv - lo[1]) // cell[1]).astype(np.int64), 0, size - 1)
    ray_cell = rcy * size + rcx
    n_cell = cell_start[ray_cell + 1] - cell_start[ray_cell]
    n_cand = n_cell + len(wide)
    worst = int(n_cand.max())
    check_allocation(worst * float(PAIR_BYTES), f"views visibility: one ray's {worst} candidate "
                     "triangles", "raise views.memory_budget_mb or simplify the scene mesh",
                     budget)
    v0 = rel[:, 0]
    e1 = rel[:, 1] - v0
    e2 = rel[:, 2] - v0
    cum = np.cumsum(n_cand)
    a = 0
    while a < num_rays:
        # the longest run of rays whose candidates fit the budget (at least one ray)
        base = cum[a - 1] if a else 0
        b = max(a + 1, int(np.searchsorted(cum, base + max_pairs, side="right")))
        counts = n_cell[a:b]
        n = int(counts.sum())
        local = np.arange(n) - np.repeat(np.cumsum(counts) - counts, counts)
        tri = cell_tris[np.repeat(cell_start[ray_cell[a:b]], counts) + local]
        ray = np.repeat(np.arange(a, b), counts)
        if len(wide):
            tri = np.concatenate([tri, np.tile(wide, b - a)])
            ray = np.concatenate([ray, np.repeat(np.arange(a, b), len(wide))])
        hit_any[np.unique(ray[_ray_hits(dirs[ray], v0[tri], e1[tri], e2[tri], max_t[ray])])] = True
        a = b
    return hit_any


def _ray_hits(d: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
              max_t: np.ndarray) -> np.ndarray:
    """Moeller-Trumbore for rays from the origin: (n,) hit at a distance in (0, max_t)."""
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    s = -v0
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("ij,ij->i", d, q) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    # a ray in the triangle's plane does not hit it (as trimesh's engines)
    area = np.einsum("ij,ij->i", e1, e1) * np.einsum("ij,ij->i", e2, e2)
    return ((det * det > 1e-24 * area) & (u >= 0) & (v >= 0) & (u + v <= 1)
            & (t > 0) & (t < max_t))


def visible_mask(mesh: trimesh.Trimesh, points: np.ndarray, camera: Camera,
                 tolerance: float, engine: str = "auto", memory_budget_mb: float = 256.0
                 ) -> np.ndarray:
    """(N,) bool: inside the field of view and not occluded (nothing is hit on the way from
    the camera to the point, up to ``tolerance`` before it).

    ``engine``: ``embree`` (trimesh with Embree, when installed), ``numpy``
    (:func:`occluded_rays`, bounded memory) or ``auto`` (embree when installed).
    """
    engine = resolve_ray_engine(engine)
    vec = points - camera.eye
    dist = np.linalg.norm(vec, axis=1)
    dirs = vec / np.maximum(dist, 1e-12)[:, None]
    cos_half = np.cos(np.radians(camera.fov_deg) / 2)
    in_view = dirs @ (-camera.direction) >= cos_half
    visible = np.zeros(len(points), dtype=bool)
    rays = np.flatnonzero(in_view)
    if len(rays) == 0:
        return visible
    if engine == "numpy":
        visible[rays] = ~occluded_rays(mesh.triangles, camera, dirs[rays], dist[rays] - tolerance,
                                       memory_budget_mb)
        return visible
    locations, index_ray, _ = mesh.ray.intersects_location(
        np.repeat(camera.eye[None], len(rays), axis=0), dirs[rays], multiple_hits=False)
    hit = np.full(len(rays), np.inf)  # no hit: nothing occludes the point
    hit[index_ray] = np.linalg.norm(locations - camera.eye, axis=1)
    visible[rays] = hit >= dist[rays] - tolerance
    return visible
