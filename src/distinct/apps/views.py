"""Best-view selection in a 3D scene by visible distinctiveness (paper section 5.3).

1. Sample the scene surface densely; cut spherical patches of ``views.patch_diameter`` (the
   network was trained on whole objects, so ~1 m crops of a room) centred by farthest point
   sampling so every sample lies well inside some patch; draw ``points_per_patch`` points
   from each patch, normalise it into the unit sphere and predict d; give every sample of the
   patch the d of its nearest predicted point; average over overlapping patches.
2. Place ``num_cameras`` cameras uniformly on the upper hemisphere around the scene centre (or
   around a user box ``views.target`` for a local best view), looking at it.
3. A sample is visible from a camera when it is inside the field of view and the ray from the
   camera to it hits no triangle before it (``views.ray_engine``: trimesh's Embree caster when
   ``embreex`` is installed, else exact ray-triangle tests on candidates from an image-space
   grid, in chunks of ``views.memory_budget_mb``; trimesh's own fallback caster builds every
   ray's candidates at once, tens of GB at the defaults). Score = mean d of the
   visible samples (inside the target box when one is given). Best view = highest score.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from omegaconf import DictConfig
from scipy.spatial import cKDTree

from distinct.apps.io import Predictor, load_predictor, write_point_ply
from distinct.apps.scenes import Scene, build_synthetic_scene, load_scene
from distinct.data.unit_sphere import normalize_unit_sphere
from distinct.distinctiveness import minmax_normalize
from distinct.memory_guard import check_allocation
from distinct.outputs import write_json
from distinct.rendering import CMAP

log = logging.getLogger(__name__)

GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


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
    """Patch-wise d of scene samples, averaged where patches overlap (see module docstring).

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
    total = np.zeros(len(points))
    count = np.zeros(len(points), dtype=np.int64)
    for m, sel, dd in zip(members, chosen, patch_d, strict=True):
        m = np.asarray(m)
        _, nearest = cKDTree(points[sel]).query(points[m])
        total[m] += dd[nearest]
        count[m] += 1
    merged = total / np.maximum(count, 1)
    if scene_normalize:
        merged = minmax_normalize(merged)
    return SceneDistinctiveness(points, merged.astype(np.float32), count, centres)


def hemisphere_directions(num: int) -> np.ndarray:
    """(num, 3) unit vectors spread uniformly over the upper hemisphere (z > 0).

    Equal-area Fibonacci spiral: heights uniform in (0, 1) (Archimedes), golden-angle azimuth.
    """
    k = np.arange(num) + 0.5
    z = k / num
    r = np.sqrt(1 - z**2)
    phi = k * GOLDEN_ANGLE
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@dataclass(eq=False)
class Camera:
    """A pinhole camera looking at ``look_at`` with z up."""

    eye: np.ndarray
    look_at: np.ndarray
    fov_deg: float

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from the look-at point to the eye."""
        v = self.eye - self.look_at
        return v / np.linalg.norm(v)

    @property
    def elevation_azimuth(self) -> tuple[float, float]:
        """Degrees, matplotlib's ``view_init`` convention."""
        x, y, z = self.direction
        return float(np.degrees(np.arcsin(np.clip(z, -1, 1)))), float(np.degrees(np.arctan2(y, x)))

    def as_dict(self) -> dict:
        elev, azim = self.elevation_azimuth
        return {"eye": self.eye, "look_at": self.look_at, "up": [0.0, 0.0, 1.0],
                "fov_deg": self.fov_deg, "elevation_deg": elev, "azimuth_deg": azim}


def hemisphere_cameras(look_at: np.ndarray, radius: float, num: int = 50, fov_deg: float = 60.0
                       ) -> list[Camera]:
    """Cameras on the upper hemisphere, far enough that a sphere of ``radius`` fills the view."""
    distance = radius / np.sin(np.radians(fov_deg) / 2)
    return [Camera(look_at + distance * v, np.asarray(look_at, dtype=np.float64), fov_deg)
            for v in hemisphere_directions(num)]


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


def camera_basis(camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of the camera (z up; straight down: x right)."""
    forward = -camera.direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right = right / max(np.linalg.norm(right), 1e-12) if np.linalg.norm(right) > 1e-9 \
        else np.array([1.0, 0.0, 0.0])
    return forward, right, np.cross(right, forward)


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


def project(camera: Camera, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection: (N, 2) image coordinates in [-1, 1] over the field of view and
    (N,) depth along the viewing direction."""
    forward, right, up = camera_basis(camera)
    v = points - camera.eye
    depth = v @ forward
    scale = np.tan(np.radians(camera.fov_deg) / 2) * np.maximum(depth, 1e-9)
    return np.stack([v @ right, v @ up], axis=1) / scale[:, None], depth


def render_view(points: np.ndarray, d: np.ndarray, view: ViewScore, title: str, path: Path
                ) -> Path:
    """What the camera sees: its visible samples projected, coloured by d, far to near."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vis = view.visible
    xy, depth = project(view.camera, points[vis])
    order = np.argsort(-depth)
    size = 6.0 * (depth.min() / depth[order]) ** 2 if len(depth) else 1.0
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    sc = ax.scatter(xy[order, 0], xy[order, 1], c=d[vis][order], cmap=CMAP, vmin=0, vmax=1,
                    s=size, linewidths=0)
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    elev, azim = view.camera.elevation_azimuth
    ax.set_title(f"{title}\nelevation {elev:.0f}°, azimuth {azim:.0f}°, "
                 f"{view.num_visible} visible points", fontsize=9)
    fig.colorbar(sc, ax=ax, fraction=0.04, pad=0.02, label="d")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


# bytes per dense scene sample: coordinates, k-d trees and the ~10 overlapping patches'
# member lists (Python ints) of predict_scene, with a margin
SCENE_BYTES_PER_POINT = 1024


def check_scene_memory(num_points: int, num_visibility_points: int, num_cameras: int,
                       limit_bytes: float | None = None) -> None:
    """Stop with the setting to change when the scene samples would not fit in memory."""
    vis = min(num_visibility_points, num_points)
    need = num_points * SCENE_BYTES_PER_POINT + vis * (num_cameras + 200)
    check_allocation(need, f"views.num_points={num_points} scene samples "
                     f"(views.num_visibility_points={num_visibility_points} x "
                     f"views.num_cameras={num_cameras} visibility masks)",
                     "lower views.num_points / views.num_visibility_points", limit_bytes)


def make_scene(vc: DictConfig, seed: int) -> Scene:
    """The user's ``views.mesh``, else the synthetic demo scene."""
    if vc.mesh not in (None, ""):
        return load_scene(str(vc.mesh))
    syn = vc.synthetic
    return build_synthetic_scene(list(syn.objects), spacing=syn.spacing,
                                 object_size=syn.object_size, margin=syn.margin, seed=seed)


def run(cfg: DictConfig, predictor: Predictor | None = None) -> dict:
    """``app=views``: per-point d of a scene, 50 scored cameras, best and worst renders."""
    vc = cfg.views
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    engine = resolve_ray_engine(str(vc.get("ray_engine", "auto")))
    budget_mb = float(vc.get("memory_budget_mb", 256))
    check_scene_memory(int(vc.num_points), int(vc.num_visibility_points), int(vc.num_cameras))
    predictor = predictor or load_predictor(cfg)
    scene = make_scene(vc, cfg.seed)
    points, faces = trimesh.sample.sample_surface(scene.mesh, int(vc.num_points), seed=cfg.seed)
    sd = predict_scene(points, predictor, vc.patch_diameter, vc.points_per_patch, vc.patch_cover,
                       cfg.reduce, cfg.batch_size, cfg.seed, vc.scene_normalize)
    t_predict = time.perf_counter() - t0
    # visibility on a subset of the samples (rays are the cost)
    keep = np.random.default_rng(cfg.seed).permutation(len(points))[: int(vc.num_visibility_points)]
    vis_points, vis_d = points[keep], sd.d[keep]
    target = None if vc.target in (None, "") else list(vc.target)
    scored, look_at, radius = target_region(vis_points, target)
    cameras = hemisphere_cameras(look_at, radius, int(vc.num_cameras), vc.fov_deg)
    t1 = time.perf_counter()
    ranked = score_views(scene.mesh, vis_points, vis_d, cameras, scored, engine=engine,
                         memory_budget_mb=budget_mb)
    t_views = time.perf_counter() - t1

    rows = [{"rank": r, "score": v.score, "num_visible": v.num_visible, **v.camera.as_dict()}
            for r, v in enumerate(ranked, start=1)]
    write_json(out_dir / "views.json", {"target": target, "patch_diameter": vc.patch_diameter,
                                        "views": rows})
    np.savez_compressed(out_dir / "scene_distinctiveness.npz", points=points, d=sd.d,
                        coverage=sd.coverage, face=faces, patch_centres=sd.centres,
                        face_objects=scene.face_objects[faces])
    write_point_ply(out_dir / "scene_distinctiveness.ply", points, sd.d)
    if vc.mesh in (None, ""):
        scene.mesh.export(out_dir / "scene.ply")
    finite = [r for r, v in enumerate(ranked) if np.isfinite(v.score)]
    worst_rank = finite[-1] if finite else len(ranked) - 1
    worst = ranked[worst_rank]
    if vc.render:
        render_view(vis_points, vis_d, ranked[0], f"best view: mean d {ranked[0].score:.3f}",
                    out_dir / "best_view.png")
        render_view(vis_points, vis_d, worst, f"worst view: mean d {worst.score:.3f}",
                    out_dir / "worst_view.png")
    summary = {"app": "views", "scene": str(vc.mesh or "synthetic"), "num_patches": len(sd.centres),
               "num_points": len(points), "num_cameras": len(cameras),
               "ray_engine": engine,
               "best": rows[0], "worst": rows[worst_rank], "predict_time_s": round(t_predict, 2),
               "views_time_s": round(t_views, 2), "wall_time_s": round(time.perf_counter() - t0, 2)}
    write_json(out_dir / "summary.json", summary)
    log.info("%d patches, %d cameras (%s): best score %.3f (elev %.0f, azim %.0f), worst %.3f",
             len(sd.centres), len(cameras), summary["ray_engine"], rows[0]["score"],
             rows[0]["elevation_deg"], rows[0]["azimuth_deg"], worst.score)
    log.info("results: %s", out_dir)
    return summary
