"""Hydra entry point: ``python evaluate.py task=<downsample|gt|fne_fpe|clusters> [overrides]``.

Importance providers come from ``conf/importance/<name>.yaml``: a task's ``providers`` list
names them and its ``checkpoints`` map adds one ``distinct`` row per checkpoint;
``importance=<name>`` (with its overrides, e.g. ``importance.k=8``) evaluates that single
provider instead.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path

import hydra
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from distinct.classifier import load_classifier
from distinct.config import CONFIG_DIR, command_line
from distinct.data.sources import resolve_path
from distinct.evaluation.importance import ImportanceProvider

log = logging.getLogger(__name__)

# task keys the app builds objects from (the rest are passed to the task's run function)
_BUILT = ("name", "run", "providers", "checkpoints", "detectors", "classifier",
          "classifier_optional", "collection",
          "eval_collection", "reference_collection")


def load_provider_config(cfg: DictConfig, name: str) -> DictConfig:
    """``conf/importance/<name>.yaml`` resolved against the evaluation config."""
    path = Path(CONFIG_DIR) / "importance" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise ValueError(f"unknown importance provider {name!r} (task.providers): "
                         f"choose from {known}")
    merged = cfg.copy()
    OmegaConf.set_struct(merged, False)
    merged.importance = OmegaConf.load(path)  # so ${device}, ${classifier.ckpt} resolve
    return merged.importance


def distinct_config(cfg: DictConfig, label: str, ckpt: str | DictConfig) -> DictConfig:
    """The ``distinct`` provider of one checkpoint, named ``label`` in tables.

    ``ckpt`` is a path, or a mapping of provider keys with at least ``ckpt``, e.g.
    ``{ckpt: last.ckpt, passes: 8, smooth_k: 16}``.
    """
    node = load_provider_config(cfg, "distinct")
    if isinstance(ckpt, DictConfig | dict):
        unknown = sorted(set(ckpt) - set(node))
        if unknown or "ckpt" not in ckpt:
            raise ValueError(f"task.checkpoints.{label}: needs 'ckpt' and only keys of "
                             f"conf/importance/distinct.yaml {sorted(node)}; got {sorted(ckpt)}")
        node.merge_with(ckpt)
    else:
        node.ckpt = ckpt
    node.name = str(label)
    return node


def build_provider(node: DictConfig) -> ImportanceProvider:
    """Instantiate one provider config with a clear error on a missing key, a bad
    checkpoint or a bad setting (the provider's own message, without Hydra's wrapper)."""
    try:
        return instantiate(node)
    except (MissingMandatoryValue, InstantiationException) as err:
        cause = err
        while isinstance(cause, InstantiationException) and cause.__cause__ is not None:
            cause = cause.__cause__
        raise ValueError(f"importance {node.get('name', '?')}: {cause}") from err


def build_providers(cfg: DictConfig, names: list[str] | None,
                    checkpoints: dict | None) -> list[ImportanceProvider]:
    """The providers of a task: ``importance=...`` alone, else ``names`` + ``checkpoints``."""
    if cfg.get("importance"):
        return [build_provider(cfg.importance)]
    nodes = [distinct_config(cfg, label, ckpt) for label, ckpt in (checkpoints or {}).items()]
    nodes += [load_provider_config(cfg, n) for n in (names or [])]
    if not nodes:
        raise ValueError("no importance provider: set task.providers=[...], "
                         "task.checkpoints={name: path} or importance=<name>")
    return [build_provider(n) for n in nodes]


def evaluate(cfg: DictConfig) -> dict:
    """Run ``cfg.task``; writes ``metrics.json`` and TensorBoard events into the run folder."""
    from torch.utils.tensorboard import SummaryWriter

    t0 = time.perf_counter()
    run_dir = Path(cfg.paths.output_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    task = cfg.task
    writer = SummaryWriter(str(run_dir / "tensorboard"))
    try:
        # every other key of the task config is an argument of its run function
        kwargs = {k: v for k, v in OmegaConf.to_container(task, resolve=True).items()
                  if k not in _BUILT and k not in task.get("detectors", [])}
        if "providers" in task:
            kwargs["providers"] = build_providers(cfg, task.providers, task.get("checkpoints"))
        for role in task.get("detectors", []):  # fne_fpe: tested, reference checkpoints
            if not task.get(role):
                raise ValueError(f"task={task.name}: set task.{role}=<checkpoint path>")
            kwargs[role] = build_provider(distinct_config(cfg, role, task[role]))
        if "classifier" in task:
            if not task.classifier and task.get("classifier_optional"):
                kwargs["classifier"] = None
            elif not task.classifier:
                raise ValueError(f"task={task.name}: needs the reference classifier: set "
                                 "classifier.ckpt=<path> (train it with `python train.py "
                                 "experiment=classifier data=modelnet10`)")
            else:
                kwargs["classifier"] = load_classifier(resolve_path(task.classifier), cfg.device)
        for key in ("collection", "eval_collection"):
            if task.get(key) is not None:
                kwargs[key] = instantiate(task[key])
        run = hydra.utils.get_method(task.run)
        metrics = run(run_dir=run_dir, writer=writer, **kwargs)
    finally:
        writer.close()
    metrics["wall_time_s"] = round(time.perf_counter() - t0, 1)
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    log.info("task %s done in %.1f s; results in %s (tensorboard --logdir %s)", task.name,
             metrics["wall_time_s"], run_dir, run_dir)
    return metrics


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="evaluate")
def hydra_main(cfg: DictConfig) -> None:
    """Hydra app of ``evaluate.py`` / ``distinct-evaluate``; a bad checkpoint, input or
    setting ends with one ``error:`` line, as ``predict.py``."""
    try:
        evaluate(cfg)
    except (ValueError, FileNotFoundError) as err:  # CheckpointError, InputError, settings
        print(f"error: {' '.join(str(err).split())}", file=sys.stderr)
        raise SystemExit(1) from None


main = command_line(hydra_main, "evaluate")


if __name__ == "__main__":
    main()
