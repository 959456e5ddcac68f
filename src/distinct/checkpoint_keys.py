"""Where a checkpoint keeps the project's own entries: written by the LightningModule
(:mod:`distinct.module`), read by :mod:`distinct.checkpointing` and the tools built on it."""

from __future__ import annotations

CHECKPOINT_KEY = "distinct"
CHECKPOINT_FORMAT = 1
SCORING_KEY = "scoring"  # checkpoint["distinct"]["scoring"]: the run's ScoreSettings
