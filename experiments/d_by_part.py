"""Where on a shape does a checkpoint's d go? Mean d per part and type on held-out planes.

Scores the held-out shapes of a part-labelled synthetic family (the same shapes
``experiments/own_collection.py`` scores: 40, generator seed 1000, unit-sphere frame) with
the network rule under several channel read-outs, and prints for each type the AUROC
against the parts that differ between the types and the mean d of every part, so a low
AUROC can be told apart: d on the wrong part, d on the place where the other type has a
part, or d spread over everything. ``--features`` also prints, per part, the mean length of
the refined per-point features and the share of points where every refined channel is zero
(one eval-mode pass over the first ``num_points`` points of each shape): a part whose
features are zero cannot be marked by any read-out of this network.

    python experiments/d_by_part.py airplanes <run>/checkpoints/last.ckpt
    python experiments/d_by_part.py tails <ckpt> --reduce max contrast --json out.json
    python experiments/d_by_part.py airplanes <ckpt> --reduce mean --features
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from distinct.data.synthetic import make_synthetic_set
from distinct.detector import Detector
from distinct.evaluation.metrics import gt_auroc

HELDOUT_SHAPES, HELDOUT_SEED = 40, 1000


def d_by_part(d: np.ndarray, held) -> dict[str, dict]:
    """Per type: AUROC against the differing parts and the mean d of each part."""
    rows = {}
    for c, name in enumerate(held.class_names):
        sel = held.labels == c
        parts = held.part_ids[sel]
        rows[name] = {"auroc": round(float(gt_auroc(d[sel], held.gt_mask[sel])), 3),
                      "mean_d": {held.part_names[p]: round(float(d[sel][parts == p].mean()), 3)
                                 for p in np.unique(parts)}}
    return rows


def features_by_part(det: Detector, held) -> dict[str, dict]:
    """Per type and part: mean L2 length of the refined features, and the share of points
    whose refined features are all zero."""
    points = torch.as_tensor(held.points[:, :det.num_points], dtype=torch.float32)
    with torch.no_grad():
        refined = det.net(points.to(det.device))["refined"].float().cpu()
    length = refined.norm(dim=-1).numpy()
    dead = (refined.abs().amax(dim=-1) == 0).numpy()
    ids = held.part_ids[:, :det.num_points]
    rows = {}
    for c, name in enumerate(held.class_names):
        sel = held.labels == c
        parts = ids[sel]
        rows[name] = {held.part_names[p]: {
            "feature_length": round(float(length[sel][parts == p].mean()), 3),
            "zero_share": round(float(dead[sel][parts == p].mean()), 3)}
            for p in np.unique(parts)}
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("family")
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--reduce", nargs="+", default=["max", "contrast"],
                    help="network read-outs (channel reductions) to compare")
    ap.add_argument("--features", action="store_true",
                    help="also the refined features' length and zero share per part")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    held = make_synthetic_set(args.family, HELDOUT_SHAPES, num_points=2048, seed=HELDOUT_SEED,
                              frame="unit_sphere")
    det = Detector.from_checkpoint(args.checkpoint)
    out = {}
    for reduce in args.reduce:
        d = det.predict_batch(held.points, rule="network", reduce=reduce)["d"]
        out[reduce] = d_by_part(d, held)
        print(f"== network, reduce={reduce}")
        for name, row in out[reduce].items():
            print(f"  {name}: AUROC {row['auroc']:.3f}  mean d per part {row['mean_d']}")
    if args.features:
        out["features"] = features_by_part(det, held)
        print("== refined features: mean length / share of points with every channel zero")
        for name, parts in out["features"].items():
            print(f"  {name}: " + ", ".join(f"{part} {v['feature_length']:.2f} / "
                                            f"{v['zero_share']:.2f}"
                                            for part, v in parts.items()))
    if args.json:
        args.json.write_text(json.dumps({"family": args.family,
                                         "checkpoint": str(args.checkpoint), **out}, indent=2))


if __name__ == "__main__":
    main()
