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


def store_scoring(checkpoint_path: str | Path, scoring: str) -> ScoreSettings:
    """Store the ``conf/scoring/<scoring>.yaml`` read-out in the checkpoint (its final
    clustering kept); returns the settings stored."""
    path = Path(CONFIG_DIR) / "scoring" / f"{scoring}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise SystemExit(f"error: scoring={scoring!r}: choose one of {known}")
    checkpoint = read_checkpoint(checkpoint_path)
    clustering = read_clustering(checkpoint)
    if clustering is None:
        raise CheckpointError(f"{checkpoint_path}: no clustering stored")
    node = OmegaConf.load(path)
    node_cfg = OmegaConf.create({"data": {"num_points": checkpoint["distinct"]["config"]
                                          ["num_points"]}, "scoring": node})
    settings = ScoreSettings.from_dict(OmegaConf.to_container(node_cfg.scoring, resolve=True))
    if settings.rule == "geometric_contrast" and not clustering.has_reference:
        raise SystemExit("error: this checkpoint stores no clustered training clouds for the "
                         "geometric contrast")
    attach_final_clustering(checkpoint_path, clustering, settings)
    return settings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("scoring", help="a file stem of conf/scoring/")
    args = ap.parse_args()
    settings = store_scoring(args.checkpoint, args.scoring)
    print(f"{args.checkpoint}: scores with {settings}")


if __name__ == "__main__":
    main()
