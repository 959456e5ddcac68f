"""Does a default ``preset=meshes`` run find the types of a user's folder?

Writes folders of procedural meshes with :func:`distinct.data.synthetic.write_mesh_folder`
(``<root>/<family>/train``: 100 meshes, generator seed 0; ``heldout``: 40, seed 1000; files
only, no part labels, un-normalised coordinates), trains on each folder exactly as a user
would::

    python train.py preset=meshes data.root=<folder> num_clusters=<types> seed=<s>

(plus ``--overrides``), then reads the run's ``metrics.json`` (bank NMI, silhouette,
cluster sizes) and scores the held-out planes with the run's ``last.ckpt``: the mean
per-shape AUROC of d against the parts that differ between the types, for the
checkpoint's default rule, the network rule and PCA curvature (training-free baseline).
The held-out points and masks come from :func:`make_synthetic_set` with the held-out
folder's seed in the unit-sphere frame (the frame ``preset=meshes`` puts every file in).

    python experiments/own_collection.py                                  # 4 folders x seeds 0-2
    python experiments/own_collection.py --families tails --seeds 0 --label so3 \\
        --overrides data.augmentation.rotation=so3 callbacks.recluster.init_bank=random
    python experiments/own_collection.py --csv docs/results/own_collection.csv --append

One row per (family, seed) to ``--csv`` with the machine and wall time of the training.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

import numpy as np

from distinct.experiment_runs import train_run
from distinct.runtime import cpu_name

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = ("airplanes", "airplanes_two", "tails", "synthetic_mix")
TRAIN_SHAPES, HELDOUT_SHAPES, HELDOUT_SEED = 100, 40, 1000
# the run's metrics.json keys each row carries
METRIC_KEYS = ("epochs", "nmi", "cluster_silhouette", "cluster_stability", "cluster_sizes",
               "clustered", "first_clustering_nmi", "first_clustering_silhouette",
               "first_clustering_held_epochs", "d_rule", "d_seed_stability")


def write_folders(root: Path, family: str) -> tuple[Path, Path]:
    from distinct.data.synthetic import write_mesh_folder

    train, heldout = root / family / "train", root / family / "heldout"
    if not train.exists():
        write_mesh_folder(family, train, TRAIN_SHAPES, seed=0)
    if not heldout.exists():
        write_mesh_folder(family, heldout, HELDOUT_SHAPES, seed=HELDOUT_SEED)
    return train, heldout


def held_out_auroc(ckpt: Path, family: str) -> dict[str, float]:
    """AUROC of d on the held-out shapes against the differing parts: default rule,
    network rule, curvature."""
    from distinct.data.synthetic import make_synthetic_set
    from distinct.detector import Detector
    from distinct.evaluation.baselines import surface_variation
    from distinct.evaluation.metrics import gt_auroc

    held = make_synthetic_set(family, HELDOUT_SHAPES, num_points=2048, seed=HELDOUT_SEED,
                              frame="unit_sphere")
    det = Detector.from_checkpoint(ckpt)
    out = det.predict_batch(held.points, all_rules=True)
    row = {"rule": det.default_rule, "reduce": det.default_reduce,
           "auroc_default": gt_auroc(out["d"], held.gt_mask),
           "auroc_network": gt_auroc(out["d_network"], held.gt_mask)}
    if "d_geometric_contrast" in out:
        row["auroc_geometric_contrast"] = gt_auroc(out["d_geometric_contrast"], held.gt_mask)
    for reduce in ("max", "mean", "contrast"):  # the network rule's other read-outs
        row[f"auroc_network_{reduce}"] = gt_auroc(
            det.predict_batch(held.points, rule="network", reduce=reduce)["d"], held.gt_mask)
    row["auroc_curvature"] = gt_auroc(surface_variation(held.points, 16), held.gt_mask)
    return row


def run(family: str, seed: int, root: Path, runs: Path, label: str,
        overrides: list[str]) -> dict:
    train, heldout = write_folders(root, family)
    num_types = len([p for p in train.iterdir() if p.is_dir()])
    run_dir = runs / f"{label}_{family}_s{seed}"
    launched = train_run(ROOT / "train.py", [
        "preset=meshes", f"data.root={train}", f"data.eval_root={heldout}",
        f"num_clusters={num_types}", f"seed={seed}", *overrides],
        run_dir, runs / f"{label}_{family}_s{seed}.log")
    row = {"label": label, "family": family, "seed": seed, **launched,
           "overrides": " ".join(overrides), "cpu": cpu_name(), "cores": os.cpu_count(),
           "load_1m": round(os.getloadavg()[0], 2)}
    metrics_path = run_dir / "metrics.json"
    if metrics_path.exists():
        m = json.loads(metrics_path.read_text())
        row.setdefault("wall_s", m.get("wall_time_s"))
        row.update({key: m.get(key) for key in METRIC_KEYS})
        row.update(held_out_auroc(run_dir / "checkpoints" / "last.ckpt", family))
    return row


def rescore(family: str, seed: int, runs: Path, label: str) -> dict:
    """The row of an existing run: its metrics.json and a fresh held-out scoring."""
    run_dir = runs / f"{label}_{family}_s{seed}"
    m = json.loads((run_dir / "metrics.json").read_text())
    row = {"label": label, "family": family, "seed": seed, "wall_s": m.get("wall_time_s"),
           "cpu": cpu_name(), "cores": os.cpu_count()}
    row.update({key: m.get(key) for key in METRIC_KEYS})
    row.update(held_out_auroc(run_dir / "checkpoints" / "last.ckpt", family))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--root", type=Path,
                        default=Path.home() / ".cache/distinct-runs/own")
    parser.add_argument("--label", default="default")
    parser.add_argument("--overrides", nargs="*", default=[])
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--append", action="store_true")
    parser.add_argument("--score-only", action="store_true",
                        help="score the existing runs of --label again (no training)")
    args = parser.parse_args()
    runs = args.root / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows = []
    for family in args.families:
        for seed in args.seeds:
            row = (rescore(family, seed, runs, args.label) if args.score_only else
                   run(family, seed, args.root, runs, args.label, args.overrides))
            rows.append(row)
            print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v)
                              for k, v in row.items() if k not in ("cpu", "overrides")}),
                  flush=True)
    if args.csv:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        new = not (args.append and args.csv.exists())
        with open(args.csv, "w" if new else "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerows(rows)
    ok = [r for r in rows if r.get("nmi") is not None]
    for family in args.families:
        nmis = [r["nmi"] for r in ok if r["family"] == family]
        if nmis:
            print(f"{family}: NMI min {min(nmis):.3f} mean {np.mean(nmis):.3f} over {len(nmis)} seeds")


if __name__ == "__main__":
    main()
