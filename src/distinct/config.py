"""Where the Hydra configs live: ``distinct/conf`` inside the package, so the ``distinct-*``
console scripts find them on any install (the repository's ``conf/`` links there)."""

from __future__ import annotations

import os
from pathlib import Path

CONFIG_DIR = os.environ.get("DISTINCT_CONFIG_DIR", str(Path(__file__).resolve().parent / "conf"))
"""The config folder (``DISTINCT_CONFIG_DIR`` overrides it)."""

PROJECT_DIR = Path(__file__).resolve().parents[2]
"""The source checkout's root for an editable install (where ``pretrained/`` lies)."""
