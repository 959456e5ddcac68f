"""Gallery of predicted distinctiveness on the 150 real ModelNet10 meshes (issue 9, item 7).

    python experiments/gallery.py [--checkpoint pretrained/modelnet10_pointcnn_c10.ckpt] \\
        [--meshes ../shared/data/modelnet10/meshes] [--samplings 4] \\
        [--figures docs/figures/gallery] [--page docs/gallery.md]

Scores every mesh under ``--meshes`` (``<class>/<split>/*.off``) with the checkpoint, as
``python predict.py`` does (``--samplings`` area samplings of ``num_points`` each, d carried
to the vertices by their 8 nearest samples), renders each mesh once coloured by vertex d
(blue 0 -> red 1) and composes one sheet per class (train meshes first, then test). Writes
the sheets, a markdown page that shows them with a per-mesh table, and the per-mesh numbers
as ``docs/results/gallery.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from distinct.checkpointing import read_checkpoint  # noqa: E402
from distinct.detector import Detector  # noqa: E402
from distinct.predict import resolve_checkpoint  # noqa: E402
from distinct.rendering import CMAP, crop_white, figure_to_array, render_point_views  # noqa: E402

VIEW = ((25.0, -55.0),)


def model_summary(ckpt: Path) -> str:
    """One line on what the checkpoint was trained on, from its model card (if it has one)."""
    card = read_checkpoint(ckpt).get("distinct", {}).get("model_card") or {}
    if not card:
        return f"`{ckpt.name}` has no model card."
    shapes = f"{card['max_shapes']:,}" if card.get("max_shapes") else "all"
    nmi = card.get("metrics", {}).get("nmi")
    return (f"The model: {card.get('epochs')} epochs on {shapes} {card.get('data')} training "
            f"shapes, {card.get('num_points')} points, C = {card.get('num_clusters')}"
            + (f", bank NMI {nmi:.2f}" if nmi is not None else "") + " (its card: "
            f"`{ckpt.with_suffix('.md').name}`). Read these as what it does, not as the "
            "paper's figures.")


def tile(pred, max_faces: int) -> np.ndarray:
    """One view of a scored mesh, coloured by vertex d, without its colorbar."""
    fig = render_point_views(np.asarray(pred.mesh.vertices), pred.vertex_d, views=VIEW,
                             faces=np.asarray(pred.mesh.faces), max_faces=max_faces)
    for extra in fig.axes[1:]:
        extra.remove()
    return crop_white(figure_to_array(fig))


def class_sheet(tiles: list[tuple[str, np.ndarray]], title: str, path: Path,
                cols: int = 5) -> None:
    """Compose (caption, image) tiles into one grid figure."""
    rows = -(-len(tiles) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 2.1 * rows), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, (caption, img) in zip(axes.flat, tiles, strict=False):  # spare cells stay blank
        ax.imshow(img)
        ax.set_title(caption, fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    bar = fig.add_axes((0.35, 0.015, 0.3, 0.012))
    fig.colorbar(plt.cm.ScalarMappable(cmap=CMAP), cax=bar, orientation="horizontal")
    bar.tick_params(labelsize=6)
    fig.savefig(path, dpi=72)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="pretrained/modelnet10_pointcnn_c10.ckpt")
    ap.add_argument("--meshes", default="../shared/data/modelnet10/meshes")
    ap.add_argument("--samplings", type=int, default=4)
    ap.add_argument("--max-faces", type=int, default=12000)
    ap.add_argument("--figures", default="docs/figures/gallery")
    ap.add_argument("--page", default="docs/gallery.md")
    ap.add_argument("--json", default="docs/results/gallery.json")
    ap.add_argument("--limit", type=int, default=0, help="meshes per class (0: all)")
    args = ap.parse_args()

    root = Path(args.meshes)
    classes = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    if not classes:
        raise SystemExit(f"--meshes {root}: no <class>/<split>/*.off folders found")
    ckpt = resolve_checkpoint(args.checkpoint)
    det = Detector.from_checkpoint(ckpt, device="cpu")
    figures, page = Path(args.figures), Path(args.page)
    figures.mkdir(parents=True, exist_ok=True)
    records, start = [], time.time()
    for cls in classes:
        files = [f for split in ("train", "test") for f in sorted((root / cls / split).glob("*.off"))]
        if args.limit:
            files = files[: args.limit]
        tiles = []
        for f in files:
            t0 = time.time()
            pred = det.predict(f, samplings=args.samplings)
            vd = np.asarray(pred.vertex_d, dtype=np.float64)
            records.append({"class": cls, "split": f.parent.name, "name": f.stem,
                            "vertices": int(len(pred.mesh.vertices)),
                            "faces": int(len(pred.mesh.faces)),
                            "mean_vertex_d": round(float(vd.mean()), 4),
                            "share_d_over_0.5": round(float((vd > 0.5).mean()), 4),
                            "seconds": round(time.time() - t0, 2)})
            tiles.append((f"{f.stem} ({f.parent.name})", tile(pred, args.max_faces)))
        class_sheet(tiles, f"{cls}: d of {ckpt.name}, {args.samplings}x{det.num_points} "
                           f"samples per mesh", figures / f"{cls}.png")
        print(f"{cls}: {len(files)} meshes, {time.time() - start:.0f} s", flush=True)

    rel = os.path.relpath(figures, page.parent)
    lines = [
        "# Gallery: distinctiveness on the 150 real ModelNet10 meshes", "",
        f"Checkpoint `{args.checkpoint}` (model card beside it), `{args.samplings}` area "
        f"samplings of {det.num_points} points per mesh, d carried to the vertices by their "
        "8 nearest samples (as `python predict.py`), blue = 0 to red = 1 per mesh. "
        "Meshes: `../shared/data/modelnet10/meshes` (10 train + 5 test per class, the first by "
        "name under 1.5 MB), untouched OFF files. Regenerate: "
        f"`python experiments/gallery.py --samplings {args.samplings}` "
        f"({time.time() - start:.0f} s, {torch.get_num_threads()} thread(s) of a "
        f"{os.cpu_count()}-core CPU).", "",
        model_summary(ckpt), ""]
    for cls in classes:
        rows = [r for r in records if r["class"] == cls]
        lines += [f"## {cls}", "", f"![{cls}]({rel}/{cls}.png)", "",
                  "| mesh | split | faces | mean vertex d | vertices with d > 0.5 |",
                  "|---|---|---|---|---|"]
        lines += [f"| {r['name']} | {r['split']} | {r['faces']} | {r['mean_vertex_d']:.3f} | "
                  f"{100 * r['share_d_over_0.5']:.1f} % |" for r in rows]
        lines.append("")
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text("\n".join(lines))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"checkpoint": args.checkpoint,
                                           "samplings": args.samplings,
                                           "wall_time_s": round(time.time() - start, 1),
                                           "meshes": records}, indent=1))
    print(f"written {page}, {figures}/*.png, {args.json}")


if __name__ == "__main__":
    main()
