"""Hydra entry point: ``python apps.py app=<retrieval|sampling|views> [overrides]``.

Each ``conf/app/<name>.yaml`` names the function that runs it (``app.run``), so adding an
application is adding a config file and a module.
"""

from __future__ import annotations

import logging

import hydra
from hydra.utils import get_method
from omegaconf import DictConfig

from distinct.config import CONFIG_DIR, command_line

log = logging.getLogger(__name__)


def run_app(cfg: DictConfig) -> dict:
    """Run the application ``cfg.app`` selects; returns its summary."""
    return get_method(cfg.app.run)(cfg)


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="apps")
def hydra_main(cfg: DictConfig) -> None:
    """``distinct-apps app=<name> checkpoint=<ckpt> ...``"""
    summary = run_app(cfg)
    log.info("%s finished in %.1f s", cfg.app.name, summary.get("wall_time_s", float("nan")))


main = command_line(hydra_main, "apps")


if __name__ == "__main__":
    main()
