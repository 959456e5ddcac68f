"""Real four- vs two-engine airplanes (ShapeNetPart, ``../shared/data/shapenet_airplanes``):
does a run find the two types, and does its d mark the outer engines of four-engine planes?

Trains as a user would (resumable; a finished run is only scored again)::

    python train.py preset=shapenet_airplanes seed=<s> [overrides]

(the preset restarts a run from seed + 1000 whose clusters are not the types at epoch 20;
``--agreement`` compares starts' clusterings at that epoch, as
``callbacks/types_check=seed_agreement`` does)

and scores the checkpoint on ``test.h5`` (160 planes, never trained on): the test planes'
clusters (nearest centroid of g) against the types, and on the 80 four-engine planes the
per-plane AUROC of d against the outer and against the inner wing engines and the mean of
d(outer) - d(inner), with PCA curvature and the geometric contrast beside::

    python experiments/shapenet_airplanes.py --label default --seeds 0 1 2
    python experiments/shapenet_airplanes.py --label pointcnn --seeds 0 --overrides backbone=pointcnn
    python experiments/shapenet_airplanes.py --table      # docs/results/shapenet_airplanes.csv
    python experiments/shapenet_airplanes.py --figure <run>/checkpoints/last.ckpt
    python experiments/shapenet_airplanes.py --agreement <run> [<seed>=<ckpt> ...]

``--figure`` draws the paper's Fig. 8 on the real planes: four test planes of each type
coloured by d, the outer (red) and inner (blue) engines beside (docs/figures/shapenet_airplanes.png).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

import h5py
import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from sklearn.metrics import f1_score, normalized_mutual_info_score

from distinct.cluster_evidence import agreement
from distinct.config import CONFIG_DIR
from distinct.data.sources import load_h5
from distinct.detector import Detector
from distinct.evaluation.baselines import surface_variation
from distinct.evaluation.metrics import gt_auroc
from distinct.experiment_runs import train_run
from distinct.runtime import cpu_name

ROOT = Path(__file__).resolve().parents[1]
# the data configs' paths.data_dir: $DISTINCT_DATA_DIR, else ../shared/data from where you launch
DATA = Path(os.environ.get("DISTINCT_DATA_DIR", "../shared/data")).resolve() / "shapenet_airplanes"
CSV = ROOT / "docs" / "results" / "shapenet_airplanes.csv"
METRIC_KEYS = ("epochs", "nmi", "cluster_sizes", "clustered", "types_test",
               "cluster_silhouette", "cluster_stability", "cluster_consensus", "d_rule",
               "types_check", "trained_seed", "seed_agreement", "seeds_agree")


def read_test(path: Path) -> dict[str, np.ndarray]:
    """The test planes as training reads them (z up, unit sphere), their types and engine
    masks."""
    planes = load_h5(path, up_axis="y")
    with h5py.File(path, "r") as f:
        return {"points": planes.points, "labels": np.asarray(planes.labels).reshape(-1),
                "outer": np.asarray(f["outer"]).astype(bool),
                "inner": np.asarray(f["inner"]).astype(bool),
                "engine": np.asarray(f["pid"]) == 3}


def engine_figures(scores: np.ndarray, test: dict[str, np.ndarray], name: str) -> dict:
    """AUROC of ``scores`` against the outer and the inner engines of the four-engine planes
    (label 0), and the mean over those planes of mean score(outer) - mean score(inner)."""
    four = test["labels"] == 0
    s, outer, inner = scores[four], test["outer"][four], test["inner"][four]
    gap = [p[o].mean() - p[i].mean() for p, o, i in zip(s, outer, inner, strict=True)
           if o.any() and i.any()]
    return {f"auroc_outer_{name}": round(gt_auroc(s, outer), 3),
            f"auroc_inner_{name}": round(gt_auroc(s, inner), 3),
            f"outer_minus_inner_{name}": round(float(np.mean(gap)), 3)}


def score(run_dir: Path, test: dict[str, np.ndarray]) -> dict:
    """The test figures of a finished run (checkpoint ``last.ckpt``)."""
    det = Detector.from_checkpoint(run_dir / "checkpoints" / "last.ckpt")
    out = det.predict_batch(test["points"], all_rules=True)
    row = {"test_nmi": round(float(normalized_mutual_info_score(test["labels"],
                                                                out["clusters"])), 3)}
    four = test["labels"] == 0
    row["test_four_engine_f1"] = round(max(  # the cluster that is most the four-engine type
        f1_score(four, out["clusters"] == c) for c in np.unique(out["clusters"])), 3)
    row.update(engine_figures(out["d"], test, "d"))
    if "d_geometric_contrast" in out:
        row.update(engine_figures(out["d_geometric_contrast"], test, "geometric_contrast"))
    row.update(engine_figures(surface_variation(test["points"], 16), test, "curvature"))
    return row


def run(label: str, seed: int, runs: Path, overrides: list[str], test: dict) -> dict:
    run_dir = runs / f"{label}_s{seed}"
    row = {"label": label, "seed": seed, "overrides": " ".join(overrides)}
    row.update(train_run(ROOT / "train.py", [
        "preset=shapenet_airplanes", f"data.path={DATA / 'train.h5'}",
        f"data.eval_path={DATA / 'test.h5'}", f"seed={seed}", *overrides],
        run_dir, runs / f"{label}_s{seed}.log"))
    if (run_dir / "metrics.json").exists():
        m = json.loads((run_dir / "metrics.json").read_text())
        row.setdefault("wall_s", m.get("wall_time_s"))
        row.update({key: round(v, 3) if isinstance(v, float) else v
                    for key, v in ((k, m.get(k)) for k in METRIC_KEYS)})
        row.update(score(run_dir, test))
    row.update(cpu=cpu_name(), cores=os.cpu_count())
    return row


def write_rows(rows: list[dict], path: Path) -> None:
    """Append ``rows`` to ``path``, replacing earlier rows of the same label and seed."""
    old = list(csv.DictReader(path.open())) if path.exists() else []
    keys = {(r["label"], str(r["seed"])) for r in rows}
    kept = [r for r in old if (r["label"], r["seed"]) not in keys]
    fields = list(dict.fromkeys([k for r in kept + rows for k in r]))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(kept + rows)


def figure(ckpt: Path, test: dict[str, np.ndarray], out: Path, per_type: int = 4) -> None:
    """Four test planes of each type: d beside the engines (four-engine planes: outer red,
    inner blue; two-engine planes: the benchmark's engine part)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from distinct.rendering import crop_white, figure_to_array, render_point_views

    det = Detector.from_checkpoint(ckpt)
    pick = np.concatenate([np.flatnonzero(test["labels"] == c)[:per_type] for c in (0, 1)])
    out_d = det.predict_batch(test["points"][pick])["d"]
    engines = np.where(test["labels"][pick, None] == 0,
                       test["outer"][pick] * 1.0 + test["inner"][pick] * 0.25,
                       test["engine"][pick] * 0.25)
    fig, axes = plt.subplots(2, 2 * per_type, figsize=(3.0 * 2 * per_type, 5.6), squeeze=False)
    for k, shape in enumerate(pick):
        row, col = divmod(k, per_type)
        marked = "outer / inner" if test["labels"][shape] == 0 else "engines"
        for j, (values, what) in enumerate(((out_d[k], "d"), (engines[k], marked))):
            panel = render_point_views(test["points"][shape], values, views=((30.0, -60.0),),
                                       point_size=3.0)
            for extra in panel.axes[1:]:
                extra.remove()
            ax = axes[row, 2 * col + j]
            ax.imshow(crop_white(figure_to_array(panel)))
            ax.set_axis_off()
            plt.close(panel)
            kind = "four-engine" if test["labels"][shape] == 0 else "two-engine"
            ax.set_title(f"{kind} {shape}: {what}", fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"written {out}")


def check_clustering(ckpt: Path, seed: int) -> tuple[np.ndarray, str]:
    """The clustering the types check makes at the end of a start's epoch ``at_epoch`` (the
    bank stored in that epoch's checkpoint, clustered as ``preset=shapenet_airplanes`` with
    ``seed`` would cluster it) and its separation figures."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["preset=shapenet_airplanes", f"seed={seed}"])
    recluster = instantiate(cfg.callbacks.recluster)
    state = torch.load(ckpt, map_location="cpu", weights_only=False)
    recluster.load_state_dict(next(v for k, v in state["callbacks"].items()
                                   if k.startswith("ReclusterCallback")))
    figures = recluster.check_types()
    return figures["assignments"], figures["types_figures"]


def expand_starts(items: list[str]) -> list[str]:
    """``seed=checkpoint`` items as given; a run folder stands for its stopped starts
    (``checkpoints/attempt<k>.ckpt`` with the seeds ``metrics.json`` lists)."""
    out = []
    for item in items:
        if "=" in item:
            out.append(item)
            continue
        run = Path(item).expanduser()
        attempts = json.loads((run / "metrics.json").read_text()).get("restarts", [])
        out += [f"{a['seed']}={run / 'checkpoints' / f'attempt{k}.ckpt'}"
                for k, a in enumerate(attempts)]
    return out


def agreement_table(starts: list[str]) -> None:
    """``seed=checkpoint`` (or ``name:seed=checkpoint``) starts at the types check's epoch:
    each start's clusters against the types (the training planes' labels) and the NMI between
    every two starts, as ``callbacks/types_check=seed_agreement`` compares them."""
    with h5py.File(DATA / "train.h5", "r") as f:
        types = np.asarray(f["label"]).reshape(-1)
    clusterings = {}
    for start in expand_starts(starts):
        name, ckpt = start.split("=", 1)  # "<seed>" or "<name>:<seed>"
        seed = int(name.rsplit(":", 1)[-1])
        clusterings[name], figures = check_clustering(Path(ckpt).expanduser(), seed)
        print(f"{name}: NMI against the types "
              f"{normalized_mutual_info_score(types, clusterings[name]):.3f}; {figures}")
    names = list(clusterings)
    print("| start | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
    for a in names:
        print(f"| {a} | " + " | ".join(f"{agreement(clusterings[a], clusterings[b]):.3f}"
                                       for b in names) + " |")


def table(path: Path) -> None:
    """A markdown table of the csv."""
    cols = ("label", "seed", "epochs", "nmi", "test_nmi", "test_four_engine_f1", "clustered",
            "auroc_outer_d", "auroc_inner_d", "outer_minus_inner_d",
            "auroc_outer_geometric_contrast", "auroc_inner_geometric_contrast",
            "auroc_outer_curvature", "auroc_inner_curvature", "wall_s")
    rows = list(csv.DictReader(path.open()))
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
    if rows:
        print(f"\nmachine: {rows[0].get('cpu')}, {rows[0].get('cores')} cores")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--label", default="default")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--overrides", nargs="*", default=[])
    ap.add_argument("--runs", type=Path,
                    default=Path.home() / ".cache" / "distinct-runs" / "shapenet" / "runs")
    ap.add_argument("--csv", type=Path, default=CSV)
    ap.add_argument("--table", action="store_true", help="print the csv as a table")
    ap.add_argument("--figure", type=Path, help="a checkpoint: draw Fig. 8 on the test planes")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "shapenet_airplanes.png")
    ap.add_argument("--agreement", nargs="+", metavar="SEED=CKPT|RUN",
                    help="starts' checkpoints at the types check's epoch (or run folders: "
                         "their stopped starts): their agreement")
    args = ap.parse_args()
    if args.table:
        table(args.csv)
        return
    if args.agreement:
        agreement_table(args.agreement)
        return
    if args.figure:
        figure(args.figure, read_test(DATA / "test.h5"), args.out)
        return
    args.runs.mkdir(parents=True, exist_ok=True)
    test = read_test(DATA / "test.h5")
    rows = [run(args.label, s, args.runs, args.overrides, test) for s in args.seeds]
    write_rows(rows, args.csv)
    table(args.csv)


if __name__ == "__main__":
    main()
