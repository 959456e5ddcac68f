"""Pictures of held-out synthetic shapes: ground truth, d of a checkpoint, curvature.

    python experiments/airplane_figures.py --checkpoint <last.ckpt> [--family airplanes] \\
        [--out docs/figures/airplanes.png] [--per-type 2]
    python experiments/airplane_figures.py --checkpoint <C=2 ckpt> <C=5 ckpt> ... \\
        --labels "C=2" "C=5" ...           # one d column per checkpoint (effect of C)

The paper's intra-class figure: for ``--per-type`` held-out shapes of each type (generator
seed 100000, as gt_auroc uses), one row with the ground-truth distinctive parts, d (the
geometric contrast when the checkpoint stores its clustered clouds, the network's multi-view
rule of the training report, and the paper's single pass) and PCA surface
variation (k = 16), each from the same oblique view; the row title gives each map's AUROC.
With several checkpoints (same family and points per cloud), one multi-view d column per
checkpoint replaces the single-pass column.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from distinct.data.sources import load_synthetic  # noqa: E402
from distinct.data.triplets import FixedSampleDataset  # noqa: E402
from distinct.detector import Detector  # noqa: E402
from distinct.evaluation.baselines import surface_variation  # noqa: E402
from distinct.evaluation.metrics import per_shape_auroc  # noqa: E402
from distinct.rendering import crop_white, figure_to_array, render_point_views  # noqa: E402
from distinct.scoring import normalize_d  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, nargs="+")
    ap.add_argument("--labels", nargs="+", help="column titles, one per checkpoint")
    ap.add_argument("--family", default="airplanes")
    ap.add_argument("--per-type", type=int, default=2)
    ap.add_argument("--frame", default=None, help="shared | unit_sphere (default: the "
                    "family's; unit_sphere for checkpoints trained before session 6)")
    ap.add_argument("--out", default="docs/figures/airplanes.png")
    args = ap.parse_args()

    labels = args.labels or [Path(c).parent.parent.name for c in args.checkpoint]
    if len(labels) != len(args.checkpoint):
        raise SystemExit(f"--labels: {len(labels)} given for {len(args.checkpoint)} checkpoints")
    detectors = [Detector.from_checkpoint(c, device="cpu") for c in args.checkpoint]
    det = detectors[0]
    if any(d.num_points != det.num_points for d in detectors):
        raise SystemExit("--checkpoint: all checkpoints must use the same points per cloud")
    col = load_synthetic(args.family, 32, 2048, seed=100000, frame=args.frame)
    fixed = FixedSampleDataset(col, det.num_points, 0)
    pick = np.concatenate([np.flatnonzero(col.labels == c)[: args.per_type]
                           for c in range(len(col.class_names))])
    pts = fixed.points(pick)
    masks = np.stack([col.gt_mask[i][fixed.indices(i)] for i in pick]).astype(float)
    maps = {"ground truth": masks}
    if len(detectors) == 1:
        if det.clustering is not None and det.clustering.has_reference:
            maps["d (geometric contrast)"] = det.predict_batch(
                pts, rule="geometric_contrast", smooth_k=16)["d"]
        maps["d (8 views, 16-NN)"] = det.predict_batch(pts, pools=col.points[pick],
                                                       rule="network", passes=8, smooth_k=16,
                                                       view_points=det.num_points)["d"]
        maps["d (single pass)"] = det.predict_batch(pts, rule="network", passes=1,
                                                    smooth_k=1, view_points=None)["d"]
    else:
        for label, d in zip(labels, detectors, strict=True):
            maps[f"d {label}"] = d.predict_batch(pts, pools=col.points[pick], rule="network",
                                                 passes=8, smooth_k=16,
                                                 view_points=d.num_points)["d"]
    maps["curvature"] = surface_variation(pts, 16)
    fig, axes = plt.subplots(len(pick), len(maps), figsize=(3.2 * len(maps), 2.6 * len(pick)),
                             squeeze=False)
    for r, shape in enumerate(pick):
        for c, (name, values) in enumerate(maps.items()):
            v = values[r]
            v = normalize_d(np.asarray(v, np.float64))
            fig_r = render_point_views(pts[r], v, views=((25.0, -55.0),), point_size=4.0)
            for extra in fig_r.axes[1:]:  # one colour scale for the whole figure: no colorbars
                extra.remove()
            img = figure_to_array(fig_r)
            ax = axes[r, c]
            ax.imshow(crop_white(img))
            ax.set_axis_off()
            auroc = "" if c == 0 else \
                f" AUROC {per_shape_auroc(values[r][None], masks[r][None])[0]:.2f}"
            ax.set_title(f"{col.names[shape]}\n{name}{auroc}" if c == 0 else f"{name}{auroc}",
                         fontsize=8)
    fig.suptitle(f"{args.family}: held-out shapes, {', '.join(labels)}",
                 fontsize=10)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    print(f"written {out}")


if __name__ == "__main__":
    main()
