"""Best views of the synthetic demo scene, scored against its ground-truth distinctive parts.

    python experiments/views_synthetic.py --checkpoint <last.ckpt of python train.py>

The scene (distinct.apps.scenes) knows which faces belong to ground-truth distinctive parts
(by default: four airplanes, whose engines and horizontal tails are the ground truth of the
default checkpoint's airplanes family, among two tables without such parts). For each of the 50
hemisphere cameras: ``gt share`` = share of its visible points on those parts, ``gt recall``
= share of all such points it sees. Compared: our best view (max mean visible d), the
conventional "most visible surface" view (max number of visible points), the median camera
and our worst view. Also the AUROC of the merged scene d against the parts (object points
only), per patch diameter.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import trimesh

from distinct.apps.cameras import hemisphere_cameras
from distinct.apps.patches import predict_scene
from distinct.apps.scenes import build_synthetic_scene
from distinct.apps.view_scores import score_views, target_region
from distinct.detector import Detector
from distinct.evaluation.metrics import per_shape_auroc


def describe(view, gt: np.ndarray) -> dict:
    """Ground-truth share and recall of what a camera sees."""
    vis = view.visible
    return {"gt_share": float(gt[vis].mean()) if vis.any() else float("nan"),
            "gt_recall": float(gt[vis].sum() / max(gt.sum(), 1)),
            "num_visible": view.num_visible, "mean_d": view.score,
            "elevation_azimuth": view.camera.elevation_azimuth}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    # airplanes (the default checkpoint's family: engines and tails are the ground truth)
    # among tables (no ground-truth part)
    ap.add_argument("--objects", nargs="+", default=[
        "airplanes/four_engine", "synthetic_mix/table", "airplanes/tail_engine",
        "airplanes/tail_engine", "synthetic_mix/table", "airplanes/four_engine"])
    ap.add_argument("--patch-diameters", type=float, nargs="+", default=[0.6, 1.0, 1.5])
    ap.add_argument("--num-points", type=int, default=40000)
    ap.add_argument("--num-visibility-points", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="outputs/experiments/views_synthetic.json")
    args = ap.parse_args()

    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    scene = build_synthetic_scene(args.objects, seed=args.seed)
    points, faces = trimesh.sample.sample_surface(scene.mesh, args.num_points, seed=args.seed)
    gt = scene.face_distinctive[faces]
    on_object = scene.face_objects[faces] >= 0
    keep = np.random.default_rng(args.seed).permutation(len(points))[: args.num_visibility_points]
    _, look_at, radius = target_region(points[keep], None)
    cameras = hemisphere_cameras(look_at, radius, 50)
    report: dict = {"checkpoint": args.checkpoint, "objects": args.objects, "runs": {}}
    print(f"scene: {len(args.objects)} objects, {len(scene.mesh.faces)} faces, "
          f"{gt[on_object].mean():.3f} of object points on ground-truth parts\n")
    print("| patch diameter | patches | AUROC (objects) | view | gt share | gt recall | "
          "visible | mean d |\n|---|---|---|---|---|---|---|---|")
    for diameter, scene_norm in [(dm, sn) for sn in (False, True) for dm in args.patch_diameters]:
        t0 = time.perf_counter()
        sd = predict_scene(points, det, diameter, seed=args.seed, scene_normalize=scene_norm)
        t_pred = time.perf_counter() - t0
        auroc = float(per_shape_auroc(sd.d[on_object][None], gt[on_object][None])[0])
        t1 = time.perf_counter()
        ranked = score_views(scene.mesh, points[keep], sd.d[keep], cameras)
        t_views = time.perf_counter() - t1
        finite = [v for v in ranked if np.isfinite(v.score)]
        by_d = {"best (ours)": finite[0], "worst (ours)": finite[-1],
                "median camera": finite[len(finite) // 2],
                "most visible surface": max(ranked, key=lambda v: v.num_visible)}
        rows = {k: describe(v, gt[keep]) for k, v in by_d.items()}
        all_share = [describe(v, gt[keep])["gt_share"] for v in finite]
        rows["mean over 50 cameras"] = {"gt_share": float(np.nanmean(all_share))}
        label = f"{diameter}{' scene-norm' if scene_norm else ''}"
        report["runs"][label] = {"num_patches": len(sd.centres), "auroc_objects": auroc,
                                         "views": rows, "predict_time_s": round(t_pred, 2),
                                         "views_time_s": round(t_views, 2)}
        for k, r in rows.items():
            print(f"| {label} | {len(sd.centres)} | {auroc:.3f} | {k} | {r['gt_share']:.3f} | "
                  f"{r.get('gt_recall', float('nan')):.3f} | {r.get('num_visible', '')} | "
                  f"{r.get('mean_d', float('nan')):.3f} |")
        print(f"<!-- {label}: predict {t_pred:.1f} s, 50 views {t_views:.1f} s -->")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2, default=float))
    print(f"written {out}")


if __name__ == "__main__":
    main()
