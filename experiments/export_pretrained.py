"""Ship a trained checkpoint under pretrained/: a slim inference copy and its model card.

    python experiments/export_pretrained.py --run outputs/modelnet10_pointcnn \\
        --name modelnet10_pointcnn_c10 [--extra-metrics outputs/evaluate/.../metrics.json]

Reads ``<run>/checkpoints/last.ckpt`` (or ``--checkpoint``, e.g. one epoch of the run),
``<run>/metrics.json`` and ``<run>/.hydra/config.yaml``, writes ``pretrained/<name>.ckpt``
(weights, network config, centroids and final clusters; no optimizer state) and
``pretrained/<name>.md`` (data, config, epochs, metrics, command).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from omegaconf import OmegaConf

from distinct.checkpoint_keys import CHECKPOINT_KEY
from distinct.checkpointing import export_inference_checkpoint, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SHOWN = ("nmi", "ari", "cluster_acc", "epochs", "num_parameters", "wall_time_s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", required=True, help="a train.py run directory")
    ap.add_argument("--name", required=True)
    ap.add_argument("--checkpoint", default=None,
                    help="which of the run's checkpoints (default <run>/checkpoints/last.ckpt), "
                         "e.g. an epoch of a run that kept them all")
    ap.add_argument("--extra-metrics", nargs="*", default=[],
                    help="metrics.json files of evaluate.py runs on this checkpoint")
    ap.add_argument("--command", default="", help="the train.py command of the run")
    ap.add_argument("--note", default="", help="a line for the card (e.g. how the run ended)")
    args = ap.parse_args()

    run = Path(args.run)
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    overrides = OmegaConf.load(run / ".hydra" / "overrides.yaml")
    ckpt = Path(args.checkpoint) if args.checkpoint else run / "checkpoints" / "last.ckpt"
    # a run stopped early, or an epoch of it, has no metrics.json of its own: its evaluations
    # (--extra-metrics) still count
    finished = args.checkpoint is None and (run / "metrics.json").exists()
    metrics = json.loads((run / "metrics.json").read_text()) if finished \
        else {"epochs": read_checkpoint(ckpt).get("epoch", -1) + 1}
    extra = {str(p): json.loads(Path(p).read_text()) for p in args.extra_metrics}
    network = read_checkpoint(ckpt)[CHECKPOINT_KEY]["config"]  # what the file rebuilds
    command = args.command or "python train.py " + " ".join(overrides)
    card = {"name": args.name, "command": command, "data": cfg.data.name,
            "data_path": str(cfg.data.get("path", "")), "max_shapes": cfg.data.get("max_shapes"),
            "num_points": network["num_points"], "num_clusters": network["num_clusters"],
            "backbone": cfg.backbone._target_, "attention": cfg.attention._target_,
            "loss": cfg.loss._target_, "epochs": metrics.get("epochs"),
            "metrics": {k: metrics[k] for k in SHOWN if k in metrics}, "evaluations": extra,
            "note": args.note}
    dst = export_inference_checkpoint(ckpt,
                                      ROOT / "pretrained" / f"{args.name}.ckpt", card)
    size_mb = dst.stat().st_size / 2**20
    lines = [f"# {args.name}", "",
             f"`{dst.relative_to(ROOT)}` ({size_mb:.1f} MB): a distinct network trained without "
             "labels; load it with `distinct.detector.Detector.from_checkpoint` or "
             f"`python predict.py ckpt={dst.relative_to(ROOT)} input=<mesh or folder>`.", "",
             *([args.note, ""] if args.note else []),
             "| field | value |", "|---|---|"]
    for key in ("command", "data", "data_path", "max_shapes", "num_points", "num_clusters",
                "backbone", "attention", "loss", "epochs"):
        lines.append(f"| {key} | `{card[key]}` |")
    lines += ["", "## Metrics of the training run (class labels used for scoring only)", "",
              "| metric | value |", "|---|---|"]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
              for k, v in card["metrics"].items()]
    for path, m in extra.items():
        lines += ["", f"## `{path}`", "", "| metric | value |", "|---|---|"]
        lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
                  for k, v in m.items()]
    (ROOT / "pretrained" / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    print(f"written {dst} ({size_mb:.2f} MB) and its card")


if __name__ == "__main__":
    main()
