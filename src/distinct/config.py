"""Where the Hydra configs live: ``distinct/conf`` inside the package, so the ``distinct-*``
console scripts find them on any install (the repository's ``conf/`` links there)."""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

CONFIG_DIR = os.environ.get("DISTINCT_CONFIG_DIR", str(Path(__file__).resolve().parent / "conf"))
"""The config folder (``DISTINCT_CONFIG_DIR`` overrides it)."""

PROJECT_DIR = Path(__file__).resolve().parents[2]
"""The source checkout's root for an editable install (where ``pretrained/`` lies)."""


_GROUP_NULL = re.compile(r"([A-Za-z_]\w*)=(null|None)")


def normalize_group_nulls(argv: list[str], config_name: str,
                          config_dir: str | Path = CONFIG_DIR) -> list[str]:
    """``argv`` with every ``<group>=null`` made a form Hydra accepts.

    Hydra rejects a config group set to null on the command line (a traceback). A group
    with a ``none`` option gets it (``attention=null`` -> ``attention=none``); one whose default
    in ``<config_name>.yaml`` is null drops its entry (``bn_schedule=null`` ->
    ``~bn_schedule``). Any other group needs an option: that ends the run with one line
    naming the group and its options.
    """
    root = Path(config_dir)
    primary = OmegaConf.load(root / f"{config_name}.yaml")
    null_defaults = {str(key).removeprefix("override ") for entry in primary.get("defaults", [])
                     if isinstance(entry, DictConfig)
                     for key, value in entry.items() if value is None}
    out = list(argv[:1])
    for arg in argv[1:]:
        match = _GROUP_NULL.fullmatch(arg)
        group = match[1] if match else None
        if group is not None and (root / group).is_dir():
            if (root / group / "none.yaml").is_file():
                arg = f"{group}=none"
            elif group in null_defaults:
                arg = f"~{group}"
            else:
                options = sorted(p.stem for p in (root / group).glob("*.yaml"))
                raise SystemExit(f"error: {arg}: the config group '{group}' needs one of "
                                 f"its options: {', '.join(options)}")
        out.append(arg)
    return out


def command_line(hydra_app: Callable[[], object], config_name: str) -> Callable[[], None]:
    """The console entry point of a ``@hydra.main`` app reading ``<config_name>.yaml``:
    ``sys.argv`` through :func:`normalize_group_nulls`, then the app."""

    def main() -> None:
        sys.argv = normalize_group_nulls(sys.argv, config_name)
        hydra_app()

    main.__doc__ = f"``{config_name}`` on the command line (``<group>=null`` accepted)."
    return main
