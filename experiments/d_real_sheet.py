"""A sheet of real meshes coloured by d: the paper's single max pass beside a checkpoint's
stored read-out (or any conf/scoring preset), one test mesh per ModelNet10 class, with the
fraction of vertices whose d exceeds 0.5.

    python experiments/d_real_sheet.py --out docs/figures/d_real_sheet.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from distinct.detector import Detector  # noqa: E402
from distinct.rendering import crop_white, figure_to_array, render_point_views  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = dict(rule="network", reduce="max", passes=1, smooth_k=1, view_points=None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "pretrained/modelnet10_pointcnn_c10.ckpt"))
    ap.add_argument("--meshes", default=str(ROOT.parent / "shared/data/modelnet10/meshes"))
    ap.add_argument("--out", default=str(ROOT / "docs/figures/d_real_sheet.png"))
    args = ap.parse_args()
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    files = [sorted((c / "test").glob("*.off"))[0] for c in sorted(Path(args.meshes).iterdir())
             if (c / "test").is_dir()]
    columns = {"paper (max, 1 pass)": PAPER, f"stored ({det.settings.reduce}, "
               f"{det.settings.passes} views, {det.settings.smooth_k}-NN)": {}}
    fig, axes = plt.subplots(len(files), len(columns), figsize=(3.4 * len(columns),
                                                               2.4 * len(files)), squeeze=False)
    fractions = {name: [] for name in columns}
    for r, path in enumerate(files):
        mesh = trimesh.load(path, process=False)
        for c, (name, settings) in enumerate(columns.items()):
            pred = det.predict(mesh, **settings)
            fractions[name].append(float((pred.vertex_d > 0.5).mean()))
            view = render_point_views(np.asarray(mesh.vertices), pred.vertex_d,
                                      views=((25.0, -55.0),), faces=np.asarray(mesh.faces))
            for extra in view.axes[1:]:
                extra.remove()
            axes[r, c].imshow(crop_white(figure_to_array(view)))
            plt.close(view)
            axes[r, c].set_axis_off()
            axes[r, c].set_title(f"{path.stem}: {name}\nvertices with d > 0.5: "
                                 f"{fractions[name][-1]:.0%}", fontsize=7)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    for name, values in fractions.items():
        print(f"{name}: mean fraction of vertices with d > 0.5 = {np.mean(values):.3f}")
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
