"""Pictures of held-out synthetic shapes: ground truth, d of a checkpoint, curvature.

    python experiments/airplane_figures.py --checkpoint <last.ckpt> [--family airplanes] \\
        [--out docs/figures/airplanes.png] [--per-type 2]

The paper's intra-class figure: for ``--per-type`` held-out shapes of each type (generator
seed 100000, as gt_auroc uses), one row with the ground-truth distinctive parts, d (the
multi-view rule of the training report, and the paper's single pass) and PCA surface
variation (k = 16), each from the same oblique view; the row title gives each map's AUROC.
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
from distinct.distinctiveness import ensemble_distinctiveness  # noqa: E402
from distinct.evaluation.baselines import surface_variation  # noqa: E402
from distinct.evaluation.metrics import per_shape_auroc  # noqa: E402
from distinct.rendering import figure_to_array, render_point_views  # noqa: E402


def crop_white(img: np.ndarray, pad: int = 4) -> np.ndarray:
    """Cut the white margin around a rendered image."""
    ink = np.flatnonzero((img < 250).any(axis=2).any(axis=0))
    rows = np.flatnonzero((img < 250).any(axis=2).any(axis=1))
    if not len(ink):
        return img
    return img[max(rows[0] - pad, 0):rows[-1] + pad, max(ink[0] - pad, 0):ink[-1] + pad]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--family", default="airplanes")
    ap.add_argument("--per-type", type=int, default=2)
    ap.add_argument("--out", default="docs/figures/airplanes.png")
    args = ap.parse_args()

    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    col = load_synthetic(args.family, 32, 2048, seed=100000)
    fixed = FixedSampleDataset(col, det.num_points, 0)
    pick = np.concatenate([np.flatnonzero(col.labels == c)[: args.per_type]
                           for c in range(len(col.class_names))])
    pts = fixed.points(pick)
    masks = np.stack([col.gt_mask[i][fixed.indices(i)] for i in pick]).astype(float)
    maps = {"ground truth": masks,
            "d (8 views, 16-NN)": ensemble_distinctiveness(det.net, pts, col.points[pick],
                                                           det.num_points, 8, 16),
            "d (single pass)": det.predict_batch(pts)["d"],
            "curvature": surface_variation(pts, 16)}
    fig, axes = plt.subplots(len(pick), len(maps), figsize=(3.2 * len(maps), 2.6 * len(pick)))
    for r, shape in enumerate(pick):
        for c, (name, values) in enumerate(maps.items()):
            v = values[r]
            v = (v - v.min()) / max(np.ptp(v), 1e-12)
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
    fig.suptitle(f"{args.family}: held-out shapes, {Path(args.checkpoint).parent.parent.name}",
                 fontsize=10)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    print(f"written {out}")


if __name__ == "__main__":
    main()
