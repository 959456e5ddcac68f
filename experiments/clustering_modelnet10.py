"""Clustering algorithms on one embedding: NMI / ARI / accuracy on ModelNet10 (supp. A).

    python experiments/clustering_modelnet10.py --checkpoint <modelnet10 last.ckpt> \\
        [--max-shapes 1000] [--seeds 0 1 2]

Every ``conf/cluster/*.yaml`` method clusters the same vectors: the checkpoint's final memory
bank (its training shapes' g, in the order of train.h5 with ``--max-shapes`` as in training)
and the g of the test shapes. The network was trained with one method (spectral_knn by
default), so this compares the algorithms on a fixed embedding, not trainings with each.
Prints a markdown table (mean +- std over seeds) and writes JSON (--out).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from distinct.checkpointing import read_checkpoint
from distinct.data.sources import load_h5
from distinct.detector import Detector
from distinct.evaluation.metrics import cluster_metrics

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "modelnet10"


def methods() -> dict[str, object]:
    """name -> the clustering function of each conf/cluster/*.yaml (partial)."""
    out = {}
    for path in sorted((ROOT / "conf" / "cluster").glob("*.yaml")):
        out[path.stem] = instantiate(OmegaConf.load(path))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--train", default=str(DATA / "train.h5"))
    ap.add_argument("--test", default=str(DATA / "test.h5"))
    ap.add_argument("--max-shapes", type=int, default=None, help="as data.max_shapes in training")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", default="outputs/experiments/clustering_modelnet10.json")
    args = ap.parse_args()

    state = read_checkpoint(args.checkpoint)["callbacks"]["ReclusterCallback"]
    bank = np.asarray(state["bank"], dtype=np.float64)
    k = int(state["num_clusters"])
    train = load_h5(args.train, max_shapes=args.max_shapes)
    if len(train) != len(bank):
        raise ValueError(f"{args.checkpoint}: bank of {len(bank)} shapes, {args.train} with "
                         f"--max-shapes {args.max_shapes} has {len(train)}: pass the "
                         "training run's data.max_shapes")
    test = load_h5(args.test)
    g_test = Detector.from_checkpoint(args.checkpoint, device="cpu").predict_batch(
        test.points[:, :1024], batch_size=64)["g"].astype(np.float64)
    sets = {"train bank": (bank, train.labels), "test g": (g_test, test.labels)}
    trained = {"train bank": cluster_metrics(train.labels, np.asarray(state["assignments"]))}
    report: dict = {"checkpoint": args.checkpoint, "num_clusters": k, "results": {},
                    "training clusters": trained}
    rows = []
    for name, fn in methods().items():
        for set_name, (vectors, labels) in sets.items():
            runs, times = [], []
            for seed in args.seeds:
                t0 = time.perf_counter()
                runs.append(cluster_metrics(labels, fn(vectors, k, seed=seed)))
                times.append(time.perf_counter() - t0)
            agg = {m: (float(np.mean([r[m] for r in runs])), float(np.std([r[m] for r in runs])))
                   for m in runs[0]}
            report["results"][f"{name} / {set_name}"] = {**agg, "seconds": float(np.mean(times))}
            rows.append(f"| {name} | {set_name} ({len(vectors)}) | "
                        + " | ".join(f"{agg[m][0]:.3f} ± {agg[m][1]:.3f}"
                                     for m in ("nmi", "ari", "cluster_acc"))
                        + f" | {np.mean(times):.2f} |")
    print(f"C = {k}; clusters the network was trained with (train bank): "
          + ", ".join(f"{m} {v:.3f}" for m, v in trained["train bank"].items()) + "\n")
    print("| method | vectors | NMI | ARI | accuracy | s |\n|---|---|---|---|---|---|")
    print("\n".join(rows))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"written {out}")


if __name__ == "__main__":
    torch.set_num_threads(2)
    main()
