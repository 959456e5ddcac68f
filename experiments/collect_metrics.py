"""Collect the metrics.json of training runs into one csv (one row per run folder).

    python experiments/collect_metrics.py outputs/effect_of_c/c* --out docs/results/effect_of_c.csv

Each row: the run folder's name, its Hydra overrides, and every scalar of its metrics.json
(columns: the union over runs, in first-seen order). A folder without metrics.json is an
error naming it (an unfinished run must not pass for a finished one).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def collect(run_dirs: list[Path]) -> list[dict]:
    """One dict per run folder: ``run``, ``overrides`` and the scalars of metrics.json."""
    rows = []
    for run in run_dirs:
        metrics_file = run / "metrics.json"
        if not metrics_file.is_file():
            raise SystemExit(f"{run}: no metrics.json (unfinished or failed run)")
        overrides = run / ".hydra" / "overrides.yaml"
        over = ([ln.strip()[2:] for ln in overrides.read_text().splitlines()
                 if ln.strip().startswith("- ")] if overrides.is_file() else [])
        metrics = json.loads(metrics_file.read_text())
        rows.append({"run": run.name, "overrides": " ".join(over),
                     **{k: v for k, v in metrics.items() if isinstance(v, (int, float))}})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (holding metrics.json)")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    rows = collect([r for r in args.runs if r.is_dir()])
    fields: list[str] = []
    for row in rows:
        fields += [k for k in row if k not in fields]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    print(f"written {args.out} ({len(rows)} runs)")


if __name__ == "__main__":
    main()
