"""Score a finished ``app=views`` run of the default synthetic scene against its ground truth.

    python experiments/views_from_run.py outputs/apps/views/<run>

Rebuilds the scene (same objects and seed as the app's defaults), reads the run's merged d and
ranked cameras, and prints per-object AUROC of d against the ground-truth parts and, for the
best, worst and most-visible-surface cameras, the share of visible points on those parts.
No network pass; the ray casting takes a few seconds.
"""

import json
import sys

import numpy as np

from distinct.apps.cameras import Camera
from distinct.apps.scenes import DEFAULT_OBJECTS, build_synthetic_scene
from distinct.apps.view_scores import score_views
from distinct.evaluation.metrics import per_shape_auroc

run = sys.argv[1]
f = np.load(f"{run}/scene_distinctiveness.npz")
scene = build_synthetic_scene(list(DEFAULT_OBJECTS), seed=0)
gt = scene.face_distinctive[f["face"]]
obj = scene.face_objects[f["face"]]
d = f["d"]
for k, name in enumerate(DEFAULT_OBJECTS):
    m = obj == k
    a = per_shape_auroc(d[m][None], gt[m][None])[0]
    print(f"{name}: AUROC {a:.3f}  mean d {d[m].mean():.3f}")
print(f"floor mean d {d[obj == -1].mean():.3f}; objects mean d {d[obj >= 0].mean():.3f}")
views = json.load(open(f"{run}/views.json"))["views"]
keep = np.random.default_rng(0).permutation(len(d))[:20000]
cams = [Camera(np.array(v["eye"]), np.array(v["look_at"]), v["fov_deg"]) for v in views]
ranked = score_views(scene.mesh, f["points"][keep], d[keep], cams)
g, o = gt[keep], obj[keep] >= 0


def desc(v):
    return f"mean d {v.score:.3f}  visible {v.num_visible}  gt share {g[v.visible].mean():.3f}  object share {o[v.visible].mean():.3f}"


print("best  ", desc(ranked[0]))
print("worst ", desc(ranked[-1]))
print("most visible", desc(max(ranked, key=lambda v: v.num_visible)))
print("mean gt share over 50", np.mean([g[v.visible].mean() for v in ranked]).round(3))
