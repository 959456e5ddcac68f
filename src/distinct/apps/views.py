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
   ray's candidates at once). Score = mean d of the visible samples (inside the target box
   when one is given). Best view = highest score.

Modules: :mod:`~distinct.apps.patches` (step 1), :mod:`~distinct.apps.cameras` (step 2),
:mod:`~distinct.apps.raycast` and :mod:`~distinct.apps.view_scores` (step 3),
:mod:`~distinct.apps.view_render` (the best and worst views' images); this one runs the app.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import trimesh
from omegaconf import DictConfig

from distinct.apps.cameras import hemisphere_cameras
from distinct.apps.io import Predictor, load_predictor, write_point_ply
from distinct.apps.patches import predict_scene
from distinct.apps.raycast import resolve_ray_engine
from distinct.apps.scenes import Scene, build_synthetic_scene, load_scene
from distinct.apps.view_render import render_view
from distinct.apps.view_scores import score_views, target_region
from distinct.memory_guard import check_allocation
from distinct.outputs import write_json

log = logging.getLogger(__name__)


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
