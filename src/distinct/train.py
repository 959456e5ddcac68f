"""Hydra entry point: ``python train.py [overrides]`` / ``distinct-train [overrides]``."""

from __future__ import annotations

import inspect
import json
import logging
import math
import shutil
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import hydra
import lightning as L
import numpy as np
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

from distinct.callbacks import DistinctivenessRenderCallback, TypesCheckCallback
from distinct.checkpointing import (
    AtomicCheckpointIO,
    CheckpointError,
    attach_final_clustering,
    check_resume_checkpoint,
)
from distinct.cluster_quality import CLUSTER_FIGURES, DESCRIPTOR_FIGURE
from distinct.config import CONFIG_DIR, command_line
from distinct.config_schema import TRAIN_SCHEMA, ConfigError, check_read_keys, validate_config
from distinct.data.sources import ShapeLoadError
from distinct.distinctiveness import select_reference
from distinct.evaluation.report import final_report
from distinct.models.network import DistinctNet
from distinct.module import DistinctModule, NonFiniteLossError
from distinct.recluster import ReclusterCallback
from distinct.runtime import check_bf16_speed, keep_freed_memory
from distinct.scoring import Clustering, Scorer, ScoreSettings

log = logging.getLogger(__name__)


def count_parameters(module: torch.nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def checkpoint_config(cfg: DictConfig) -> dict:
    """The resolved settings a checkpoint needs to rebuild its network for prediction."""
    def part(key: str):
        node = OmegaConf.select(cfg, key)
        return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node

    return {"backbone": part("backbone"), "attention": part("attention"),
            "pooling": part("pooling"), "num_points": part("data.num_points"),
            "data_name": part("data.name"), "num_clusters": part("num_clusters"),
            "reduce": part("scoring.reduce"),
            "up_axis": part("data.up_axis") or "z", "scale_axes": bool(part("data.scale_axes"))}


def build_module(cfg: DictConfig) -> L.LightningModule:
    """Network, loss, optimiser and schedule from the composed config.

    A ``module`` node (``_target_``) replaces DistinctModule, e.g. experiment=classifier.
    """
    if cfg.get("module"):
        return instantiate(cfg.module)
    net = DistinctNet(backbone=instantiate(cfg.backbone), attention=instantiate(cfg.attention),
                      pooling=instantiate(cfg.pooling) if cfg.get("pooling") else None)
    return DistinctModule(
        net=net,
        criterion=instantiate(cfg.loss),
        optimizer=instantiate(cfg.optim),
        scheduler=instantiate(cfg.scheduler) if cfg.get("scheduler") else None,
        config=checkpoint_config(cfg),
        separate_passes=cfg.get("separate_passes", False),
    )


def _json_safe(metrics: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in metrics.items()}


def instantiate_data(cfg: DictConfig):
    """The datamodule; a bad path or file surfaces as our own clear error, not Hydra's wrapper.

    Hydra wraps every exception of an instantiated target in ``InstantiationException``;
    for input errors (missing path, unusable files) the original message already names the
    config key and the file, so that is what the user sees.
    """
    from hydra.errors import InstantiationException

    target = hydra.utils.get_class(cfg.data._target_)
    check_read_keys(cfg, "data", set(inspect.signature(target).parameters))
    try:
        return instantiate(cfg.data)
    except InstantiationException as err:
        cause = err.__cause__
        while isinstance(cause, InstantiationException):
            cause = cause.__cause__
        if isinstance(cause, (FileNotFoundError, ShapeLoadError)):
            raise cause from None
        raise


def write_skipped_inputs(datamodule, run_dir: Path) -> int:
    """List every input file that was skipped in ``skipped_inputs.txt``; returns the count.

    One ``<path>\t<reason>`` line each, the path as the file system's bytes (a name that is
    not UTF-8 stays byte-exact: read the list back with ``errors="surrogateescape"``).
    """
    skipped = [item for col in (datamodule.train_collection, datamodule.eval_collection)
               if col is not None for item in col.skipped]
    if skipped:
        (run_dir / "skipped_inputs.txt").write_text(
            "".join(f"{p}\t{' '.join(why.split())}\n" for p, why in skipped),
            encoding="utf-8", errors="surrogateescape")
        log.warning("skipped %d unusable input files, listed in %s", len(skipped),
                    run_dir / "skipped_inputs.txt")
    return len(skipped)


def final_scorer(cfg: DictConfig, net, recluster, pools: np.ndarray, device) -> Scorer:
    """The scorer of a finished run: its final clustering (with the training pools the
    geometric contrast compares with, balanced over the clusters) and ``cfg.scoring``'s d
    settings. With a single populated cluster the contrast is undefined: d is the network's.
    """
    assignments = np.asarray(recluster.assignments, dtype=np.int64)
    settings = ScoreSettings.from_dict(OmegaConf.to_container(cfg.scoring, resolve=True))
    clustering = Clustering(centroids=np.asarray(recluster.centroids, dtype=np.float32),
                            assignments=assignments)
    if len(np.unique(assignments)) >= 2:
        keep = select_reference(assignments, int(cfg.report.contrast_reference_shapes))
        clustering.reference_points = pools[keep]
        clustering.reference_clusters = assignments[keep]
        clustering.extra["index"] = keep
    elif settings.rule == "geometric_contrast":  # report what we can rather than lose the run
        log.warning("scoring.rule=geometric_contrast needs >= 2 populated clusters; the final "
                    "clustering has one, so d is the network's")
        settings = replace(settings, rule="network")
    return Scorer(net, settings, clustering, device)


def checkpoint_score_settings(settings: ScoreSettings) -> dict:
    """The d settings every checkpoint of the run stores until the final one replaces them:
    the run's, with the network rule for the geometric contrast, whose clustered reference
    clouds only the final checkpoint carries."""
    if settings.rule == "geometric_contrast":
        settings = replace(settings, rule="network")
    return settings.to_dict()


def report_separation(metrics: dict) -> None:
    """Say in the console whether the run found types, which test decided and what to change:
    without types d means nothing."""
    nmi = f", NMI {metrics['nmi']:.3f} against the labels" if "nmi" in metrics else ""
    figures = ", ".join(f"{k.removeprefix('cluster_')} {metrics[k]:.3f}" for k in
                        CLUSTER_FIGURES if k in metrics)
    log.info("clusters: sizes %s, %s%s", metrics.get("cluster_sizes"), figures, nmi)
    if metrics.get("clustered"):
        return
    test = metrics.get("types_test", "")
    cause = (" The network's clusters hardly separate the shapes' aligned parts: they split a "
             "continuum (of proportions, most often) rather than types."
             if test == DESCRIPTOR_FIGURE else "")
    log.warning("no types found (%s fails: %s): d is not meaningful.%s If the collection has "
                "types, train longer (trainer.max_epochs) or set num_clusters to their "
                "number; a collection of one type has no distinctive regions against itself",
                test, metrics.get("types_figures", ""), cause)


def instantiate_callbacks(cfg: DictConfig | None, logger_on: bool = True) -> list:
    """The callbacks of ``cfg.callbacks`` in their config order (a null entry is dropped;
    the learning-rate monitor only with a logger)."""
    from lightning.pytorch.callbacks import LearningRateMonitor

    callbacks = []
    for node in (cfg or {}).values():
        if node is None or "_target_" not in node:
            continue
        callback = instantiate(node)
        if isinstance(callback, LearningRateMonitor) and not logger_on:
            continue
        callbacks.append(callback)
    return callbacks


def fit_or_explain(trainer: L.Trainer, module: DistinctModule, datamodule, ckpt_path,
                   run_dir: Path) -> None:
    """``trainer.fit``; a NaN loss stops with where it happened and the last good checkpoint.

    Checkpoints are written at epoch ends only (never on an exception), so ``last.ckpt`` is
    the state before the epoch that diverged.
    """
    try:
        trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path)
    except NonFiniteLossError as err:
        last = run_dir / "checkpoints" / "last.ckpt"
        good = last if last.is_file() else ckpt_path
        where = (f"the last good checkpoint is {good} (resume with ckpt_path={good})"
                 if good else "no checkpoint was written yet")
        raise FloatingPointError(f"training stopped: {err}; {where}") from None


@dataclass
class Run:
    """What one attempt of a run trains with: the module, its trainer, logger and the
    callbacks ``train`` reads back."""

    module: L.LightningModule
    trainer: L.Trainer
    logger: object
    recluster: ReclusterCallback | None
    checkpoint: ModelCheckpoint | None
    render: DistinctivenessRenderCallback | None
    types_check: TypesCheckCallback | None
    num_params: int


def build_run(cfg: DictConfig, settings: ScoreSettings, seed: int, version: str = "") -> Run:
    """The module, callbacks, logger and trainer of one attempt: ``cfg`` with ``seed`` (an
    attempt after a restart draws its network, bank and clusterings from its own seed) and its
    logs under the logger's ``version``."""
    if seed != cfg.seed:
        cfg = OmegaConf.merge(cfg, {"seed": seed})
        L.seed_everything(seed, workers=True)
    callbacks = instantiate_callbacks(cfg.get("callbacks"), logger_on=bool(cfg.get("logger")))
    found = {kind: next((c for c in callbacks if isinstance(c, kind)), None) for kind in
             (ReclusterCallback, ModelCheckpoint, DistinctivenessRenderCallback,
              TypesCheckCallback)}
    module = build_module(cfg)
    if isinstance(module, DistinctModule):
        module.score_settings = checkpoint_score_settings(settings)
    logger = instantiate(cfg.logger, **({"version": version} if version else {})) \
        if cfg.get("logger") else False
    if cfg.get("bn_schedule"):
        callbacks.append(instantiate(cfg.bn_schedule))
    trainer: L.Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=logger,
                                     plugins=[AtomicCheckpointIO()])
    if str(trainer.precision).startswith("bf16"):
        check_bf16_speed(trainer.strategy.root_device, f"trainer.precision={trainer.precision}")
    if logger:
        logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    return Run(module, trainer, logger, found[ReclusterCallback], found[ModelCheckpoint],
               found[DistinctivenessRenderCallback], found[TypesCheckCallback],
               count_parameters(module.net))


def keep_attempt(run: Run, seed: int, index: int) -> dict:
    """Keep the checkpoint of an attempt the types check stopped
    (``checkpoints/attempt<index>.ckpt``: for inspection, and where a check continues it;
    none without the checkpoint callback) with its seed, figures and clustering."""
    if run.checkpoint is not None and run.trainer.is_global_zero:
        folder = Path(run.checkpoint.dirpath)
        shutil.copyfile(folder / "last.ckpt", folder / f"attempt{index}.ckpt")
    run.trainer.strategy.barrier()
    return {"seed": seed, "types_figures": run.types_check.figures["types_figures"],
            "assignments": run.types_check.figures["assignments"]}


def attempt_version(index: int) -> str:
    """The logger version of attempt ``index``: the run's own logs for the first."""
    return f"attempt{index}" if index else ""


def train(cfg: DictConfig) -> dict[str, float]:
    """Train, checkpoint, report. Returns the final metrics (also written to metrics.json)."""
    validate_config(cfg, TRAIN_SCHEMA)  # types and ranges, before any work
    t0 = time.perf_counter()
    if cfg.get("keep_freed_memory"):
        keep_freed_memory()
    run_dir = Path(cfg.paths.output_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True)

    try:  # fail before training, not in the report at its end
        settings = ScoreSettings.from_dict(OmegaConf.to_container(cfg.scoring, resolve=True))
    except ValueError as err:
        raise ValueError(f"scoring.{err}") from None
    ckpt_path = (check_resume_checkpoint(cfg.ckpt_path, checkpoint_config(cfg))
                 if cfg.get("ckpt_path") else None)
    datamodule = instantiate_data(cfg)
    train_set = datamodule.train_collection
    num_skipped = write_skipped_inputs(datamodule, run_dir)
    attempts: list[dict] = []  # attempts stopped by the types check
    seed, version, decision = int(cfg.seed), "", None
    while True:
        run = build_run(cfg, settings, seed, version)
        if run.recluster is not None:  # None: the classifier
            run.recluster.check_num_clusters(len(train_set))  # fail before any training
        if run.types_check is not None:  # the last attempt is trained to the end
            if run.types_check.resumes_attempts and run.checkpoint is None:
                raise ConfigError(f"callbacks.types_check ({type(run.types_check).__name__}) "
                                  "continues a stopped start from its checkpoint: keep "
                                  "callbacks.checkpoint")
            run.types_check.begin_attempt(attempts, resumed=decision is not None
                                          and decision.resume is not None)
        if not attempts:
            log.info("data: %d training shapes (%s), %d points per cloud; network: %s + %s, "
                     "%d parameters (%.3f M)", len(train_set), cfg.data.get("name", "?"),
                     datamodule.num_points,
                     type(getattr(run.module.net, "backbone", run.module.net)).__name__,
                     type(getattr(run.module.net, "attention", None)).__name__,
                     run.num_params, run.num_params / 1e6)
        fit_or_explain(run.trainer, run.module, datamodule, ckpt_path, run_dir)
        if run.types_check is None or not run.types_check.stopped:
            break
        attempts.append(keep_attempt(run, seed, len(attempts)))
        decision = run.types_check.next_attempt(attempts, int(cfg.seed))
        seed = decision.seed
        if decision.resume is None:
            version, ckpt_path = attempt_version(len(attempts)), None
            log.warning("epoch %d: %s: restarting from seed %d (restart %d of %d)",
                        run.types_check.at_epoch, decision.reason, seed, len(attempts),
                        run.types_check.max_restarts)
        else:
            version = attempt_version(decision.resume)
            ckpt_path = str(Path(run.checkpoint.dirpath) / f"attempt{decision.resume}.ckpt")
            log.info("epoch %d: %s: continuing the start from seed %d to the end",
                     run.types_check.at_epoch, decision.reason, seed)
    trainer, module, recluster = run.trainer, run.module, run.recluster
    checkpoint, render, logger, num_params = run.checkpoint, run.render, run.logger, run.num_params
    if checkpoint is not None and trainer.current_epoch % checkpoint.every_n_epochs:
        # the last epoch was not checkpointed
        trainer.save_checkpoint(Path(checkpoint.dirpath) / "last.ckpt")  # collective under DDP

    metrics: dict[str, float] = {}
    if trainer.is_global_zero:
        metrics = {k.replace("train/", ""): float(v) for k, v in trainer.callback_metrics.items()
                   if k.startswith(("train/", "val/"))}
        if recluster is not None:
            scorer = final_scorer(cfg, module.net, recluster, train_set.points, module.device)
            metrics.update(final_report(scorer, datamodule, run_dir,
                                        curvature_k=cfg.report.curvature_k,
                                        quality_shapes=cfg.report.quality_shapes,
                                        reference_index=scorer.clustering.extra.get("index")))
            last = Path(checkpoint.dirpath if checkpoint else run_dir / "checkpoints") / "last.ckpt"
            if last.is_file():  # predict.py, evaluate.py and the apps score as the report did
                attach_final_clustering(last, scorer.clustering, scorer.settings)
            final = run_dir / ("distinctiveness_eval.npz" if datamodule.eval_set is not None
                               else "distinctiveness.npz")
            if render is not None:
                with np.load(final) as arrays:
                    render.render_final(trainer, dict(arrays), scorer.settings.rule)
            metrics.update(recluster.first_clustering)
            if recluster.first_clustering:  # epochs the first clusters were trained
                metrics["first_clustering_held_epochs"] = min(recluster.hold_epochs,
                                                              trainer.current_epoch)
            metrics.update(recluster.separation())
            report_separation(metrics)
        if run.types_check is not None and run.types_check.figures is not None:
            metrics["types_check"] = run.types_check.figures["types_figures"]
        elif decision is not None and decision.resume is not None:  # checked before stopping
            metrics["types_check"] = attempts[decision.resume]["types_figures"]
        if attempts:  # restarted: the seed that was finished, and the attempts stopped
            metrics.update(trained_seed=seed, restarts=[
                {k: v for k, v in a.items() if k != "assignments"} for a in attempts],
                **decision.figures)
            if decision.figures.get("seeds_agree") is False:
                log.warning("no two of %d starts cluster the collection alike (%s): the "
                            "clusters may not be types", len(attempts),
                            decision.figures["seed_agreement"])
        metrics.update({"epochs": trainer.current_epoch, "num_parameters": num_params,
                        "skipped_inputs": num_skipped,
                        "wall_time_s": round(time.perf_counter() - t0, 1)})
        (run_dir / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2) + "\n")
        if logger and hasattr(logger, "log_metrics"):
            logger.log_metrics({f"final/{k}": v for k, v in metrics.items()
                                if isinstance(v, float) and not math.isnan(v)},
                               step=trainer.global_step)
        shown = {k: round(v, 4) if isinstance(v, float) else v for k, v in metrics.items()
                 if k in ("loss", "nmi", "ari", "cluster_acc", "cluster_silhouette",
                          "cluster_stability", "d_rule", "gt_auroc",
                          "gt_auroc_network", "curvature_auroc", "rarity_auroc",
                          "d_seed_stability", "d_rotation_stability", "d_peak_fraction")}
        log.info("final metrics: %s", shown)
        log.info("results:    %s", run_dir)
        log.info("checkpoint: %s", run_dir / "checkpoints" / "last.ckpt")
        log.info("metrics:    %s", run_dir / "metrics.json")
        log.info("tensorboard --logdir %s", run_dir)
    return metrics


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="train")
def hydra_main(cfg: DictConfig) -> float | None:
    """Hydra app; returns ``cfg.optimized_metric`` for sweepers (Optuna). A bad setting,
    checkpoint or data path ends with one ``error:`` line."""
    try:
        metrics = train(cfg)
    except (ConfigError, CheckpointError, ShapeLoadError, FileNotFoundError) as err:
        print(f"error: {type(err).__name__}: {' '.join(str(err).split())}", file=sys.stderr)
        raise SystemExit(1) from None
    name = cfg.get("optimized_metric")
    return metrics.get(name) if name else None


main = command_line(hydra_main, "train")


if __name__ == "__main__":
    main()
