"""Acceptance runs of the core issue: the default and the two other airplane pairs.

    python experiments/core_acceptance.py [--seeds 0 1] [--extra key=value ...]

Runs ``python train.py data=<pair> seed=<s>`` for airplanes, airplanes_two and tails, then
prints one table row per run with wall time, cluster NMI, gt_auroc of d (held-out shapes)
and of both d rules (geometric contrast, network), every other reduce rule, the spatial
attention weights and the curvature / random / population-rarity baselines on the same
points. Results: outputs/acceptance/<pair>_s<seed>/metrics.json and a summary at
outputs/acceptance/summary.csv.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from distinct.outputs import write_csv

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ["d_rule", "gt_auroc", "gt_auroc_geometric_contrast", "gt_auroc_network",
           "gt_auroc_single", "gt_auroc_max", "gt_auroc_contrast", "gt_auroc_l2",
           "gt_auroc_mean",
           "gt_auroc_spatial_attention", "curvature_auroc", "random_auroc", "rarity_auroc", "nmi",
           "cluster_acc", "wall_time_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", nargs="+", default=["airplanes", "airplanes_two", "tails"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--extra", nargs="*", default=[], help="more Hydra overrides")
    args = parser.parse_args()
    out_root = ROOT / "outputs" / "acceptance"
    rows = []
    for pair in args.pairs:
        for seed in args.seeds:
            run_dir = out_root / f"{pair}_s{seed}"
            cmd = [sys.executable, str(ROOT / "train.py"), f"data={pair}", f"seed={seed}",
                   f"hydra.run.dir={run_dir}", "trainer.enable_progress_bar=false", *args.extra]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            if proc.returncode != 0:
                print(proc.stderr[-2000:], file=sys.stderr)
                raise SystemExit(f"run failed: {' '.join(cmd)}")
            m = json.loads((run_dir / "metrics.json").read_text())
            row = {"pair": pair, "seed": seed, "process_s": round(time.perf_counter() - t0, 1),
                   **{k: m.get(k) for k in COLUMNS},
                   # per shape type: which side of the pair d works on
                   "per_type": ";".join(f"{k[len('gt_auroc_type_'):]}={v:.3f}" for k, v in m.items()
                                        if k.startswith("gt_auroc_type_"))}
            rows.append(row)
            print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in row.items()), flush=True)
    out_root.mkdir(parents=True, exist_ok=True)
    write_csv(out_root / "summary.csv", rows)
    print(f"summary: {out_root / 'summary.csv'}")


if __name__ == "__main__":
    main()
