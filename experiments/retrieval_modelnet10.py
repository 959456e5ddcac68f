"""Retrieval on ModelNet10 test: h (several Delta_d) vs g vs the D2 shape distribution.

    python experiments/retrieval_modelnet10.py --checkpoint <modelnet10 last.ckpt>

Every test shape queries the other 898 (leave-one-out); relevant = same class. Prints a
markdown table of precision@1/5/10 and mAP and writes it as JSON beside the checkpoint's run
(or --out). One network pass serves all thresholds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from distinct.apps.retrieval import (
    d2_histogram,
    distinctive_features,
    finish_guided,
    network_clouds,
    retrieval_metrics,
)
from distinct.data.sources import load_h5
from distinct.detector import Detector

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", default=str(ROOT.parent / "shared/data/modelnet10/test.h5"))
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.3, 0.5, 0.7, 0.9])
    ap.add_argument("--num-points", type=int, default=None,
                    help="points per shape given to the network (default: the checkpoint's)")
    ap.add_argument("--max-shapes", type=int, default=None)
    ap.add_argument("--out", default="outputs/experiments/retrieval_modelnet10.json")
    args = ap.parse_args()

    t0 = time.perf_counter()
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    coll = load_h5(args.data, max_shapes=args.max_shapes)
    clouds = network_clouds(coll, args.num_points or det.num_points)
    raw_h = {t: [] for t in args.thresholds}
    none = {t: [] for t in args.thresholds}
    g = []
    for start in range(0, len(clouds), 32):
        out = det.predict_batch(clouds[start:start + 32], keep_refined=True)
        g.append(out["g"])
        for t in args.thresholds:
            h, fb = distinctive_features(out["refined"], out["d"], t)
            raw_h[t].append(h)
            none[t].append(fb)
    t_net = time.perf_counter() - t0
    g = np.concatenate(g)
    rows = {"g (network global feature)": g,
            "D2 shape distribution": d2_histogram(clouds, bins=64, num_pairs=8192)}
    for t in args.thresholds:
        h, fb = np.concatenate(raw_h[t]), np.concatenate(none[t])
        rows[f"h, Delta_d={t}"] = finish_guided(h, fb, g, t, normalize=True)
        rows[f"h, Delta_d={t}, unnormalised"] = finish_guided(h, fb, g, t, normalize=False)
    results = {name: retrieval_metrics(desc, coll.labels) for name, desc in rows.items()}
    wall = time.perf_counter() - t0

    print(f"\nModelNet10 test, {len(coll)} shapes, {clouds.shape[1]} points, leave-one-out; "
          f"checkpoint {args.checkpoint}\n")
    print("| descriptor | P@1 | P@5 | P@10 | mAP |\n|---|---|---|---|---|")
    for name, m in results.items():
        print(f"| {name} | {m['precision@1']:.3f} | {m['precision@5']:.3f} | "
              f"{m['precision@10']:.3f} | {m['mAP']:.3f} |")
    print(f"\nnetwork pass {t_net:.1f} s, total {wall:.1f} s")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"checkpoint": args.checkpoint, "num_shapes": len(coll),
                               "num_points": int(clouds.shape[1]), "results": results,
                               "network_time_s": t_net, "wall_time_s": wall}, indent=2))
    print(f"written {out}")


if __name__ == "__main__":
    main()
