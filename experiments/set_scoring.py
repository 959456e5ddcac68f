"""Store a ``conf/scoring/<name>.yaml`` read-out in a checkpoint, so predict.py, evaluate.py and
the apps score with it by default (the checkpoint's final clustering is kept).

    python experiments/set_scoring.py pretrained/modelnet10_pointcnn_c10.ckpt network_contrast
"""

from __future__ import annotations

import argparse
from pathlib import Path

from omegaconf import OmegaConf

from distinct.checkpointing import (
    CheckpointError,
    attach_final_clustering,
    read_checkpoint,
    read_clustering,
)
from distinct.config import CONFIG_DIR
from distinct.scoring import ScoreSettings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("scoring", help="a file stem of conf/scoring/")
    args = ap.parse_args()
    path = Path(CONFIG_DIR) / "scoring" / f"{args.scoring}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise SystemExit(f"error: scoring={args.scoring!r}: choose one of {known}")
    checkpoint = read_checkpoint(args.checkpoint)
    clustering = read_clustering(checkpoint)
    if clustering is None:
        raise CheckpointError(f"{args.checkpoint}: no clustering stored")
    node = OmegaConf.load(path)
    node_cfg = OmegaConf.create({"data": {"num_points": checkpoint["distinct"]["config"]
                                          ["num_points"]}, "scoring": node})
    settings = ScoreSettings.from_dict(OmegaConf.to_container(node_cfg.scoring, resolve=True))
    if settings.rule == "geometric_contrast" and not clustering.has_reference:
        raise SystemExit("error: this checkpoint stores no clustered training clouds for the "
                         "geometric contrast")
    attach_final_clustering(args.checkpoint, clustering, settings)
    print(f"{args.checkpoint}: scores with {settings}")


if __name__ == "__main__":
    main()
