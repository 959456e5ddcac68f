"""The one validation of a composed config: types and allowed ranges, before any work.

Each checked section is a dataclass. OmegaConf checks the field types (merging the section
into its structured config: ``"abc"`` or ``2.5`` for an ``int`` fails, ``null`` only where
the type allows ``None``); the field's :class:`Range` checks the value. Only keys the
composed config has are checked, so every config group stays composable.

    validate_config(cfg, TRAIN_SCHEMA)     # train.py, first thing
    validate_config(cfg, PREDICT_SCHEMA)   # predict.py

A bad value raises :class:`ConfigError` naming the key, the value and the allowed range, e.g.
``data.num_points=-3: must be an integer >= 1``. :func:`resume_mismatch` names the first
setting in which a resumed run differs from its checkpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException


class ConfigError(ValueError):
    """A config value of the wrong type or outside its allowed range."""


@dataclass(frozen=True)
class Range:
    """``low <= value <= high`` (``<`` where open); ``None``: unbounded on that side."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def __str__(self) -> str:
        if self.low is not None and self.high is not None:
            return (f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                    f"{')' if self.high_open else ']'}")
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return "finite"


def allowed(low: float | None = None, high: float | None = None, *, low_open: bool = False,
            high_open: bool = False) -> Any:
    """A schema field whose value must lie in the range (absent keys are not checked)."""
    return field(default=MISSING,
                 metadata={"range": Range(low, high, low_open=low_open, high_open=high_open)})


# ---------------------------------------------------------------------------- train.py
@dataclass
class RunSchema:
    seed: int = allowed()
    num_clusters: int | None = allowed(2)  # a contrast needs another cluster


@dataclass
class DataSchema:
    num_points: int = allowed(1)
    batch_size: int = allowed(1)
    pool_size: int | None = allowed(1)
    num_workers: int = allowed(0)
    num_shapes: int | None = allowed(1)
    num_eval_shapes: int | None = allowed(0)
    max_shapes: int | None = allowed(1)
    num_classes: int | None = allowed(2)


@dataclass
class LossSchema:
    alpha: float = allowed(0)  # < 0 would train the contrastive term backwards
    tau: float = allowed(0, low_open=True)
    dropout: float = allowed(0, 1, high_open=True)
    margin: float = allowed(0, low_open=True)


@dataclass
class OptimSchema:
    lr: float = allowed(0, low_open=True)
    weight_decay: float = allowed(0)


@dataclass
class ScoringSchema:
    """The d settings (``scoring``; their choices are checked by
    :class:`distinct.scoring.ScoreSettings`)."""

    passes: int = allowed(1)
    smooth_k: int = allowed(1)
    view_points: int | None = allowed(1)
    up_axis: int = allowed(0, 2)
    temperature: float = allowed(0)


@dataclass
class PoolingSchema:
    p: float = allowed(0, low_open=True)
    eps: float = allowed(0, low_open=True)


@dataclass
class ReportSchema:
    contrast_reference_shapes: int = allowed(1)
    curvature_k: int = allowed(1)
    quality_shapes: int = allowed(0)


@dataclass
class RenderSchema:
    every_n_epochs: int = allowed(0)
    num_shapes: int = allowed(0)


@dataclass
class CheckpointSchema:
    every_n_epochs: int = allowed(1)


@dataclass
class ReclusterSchema:
    every_n_epochs: int = allowed(1)
    bank_batch_size: int = allowed(1)
    embedding_every_n_epochs: int = allowed(0)
    release_silhouette: float | None = allowed(-1, 1)


TRAIN_SCHEMA: dict[str, type] = {"": RunSchema, "data": DataSchema, "loss": LossSchema,
                                 "optim": OptimSchema, "scoring": ScoringSchema,
                                 "pooling": PoolingSchema,
                                 "report": ReportSchema, "callbacks.render": RenderSchema,
                                 "callbacks.checkpoint": CheckpointSchema,
                                 "callbacks.recluster": ReclusterSchema}


# ---------------------------------------------------------------------------- predict.py
@dataclass
class PredictSchema:
    num_points: int | None = allowed(1)
    samplings: int = allowed(1)
    passes: int | None = allowed(1)
    smooth_k: int | None = allowed(1)
    seed: int = allowed(0)
    batch_size: int = allowed(1)


@dataclass
class ProjectionSchema:
    neighbors: int = allowed(1)
    radius: float | None = allowed(0, low_open=True)


@dataclass
class ExportSchema:
    max_faces: int = allowed(1)
    view_faces: int = allowed(1)
    view_points: int = allowed(1)


PREDICT_SCHEMA: dict[str, type] = {"predict": PredictSchema, "projection": ProjectionSchema,
                                   "export": ExportSchema}


def _kind(f) -> str:
    name = "an integer" if "int" in str(f.type) else "a number"
    return f"null or {name}" if "None" in str(f.type) else name


def _shown(value: Any) -> str:
    return "null" if value is None else repr(value) if isinstance(value, str) else str(value)


def validate_section(node: DictConfig, schema: type, prefix: str = "") -> None:
    """Check the keys of ``node`` that ``schema`` declares; raise :class:`ConfigError`."""
    present = {f.name: f for f in fields(schema) if f.name in node}
    dotted = f"{prefix}." if prefix else ""
    for name, f in present.items():
        raw = node[name]
        try:  # one key at a time, so the error names it
            value = OmegaConf.merge(OmegaConf.structured(schema), {name: raw})[name]
        except OmegaConfBaseException:
            raise ConfigError(f"{dotted}{name}={_shown(raw)}: must be {_kind(f)} "
                              f"{f.metadata['range']}") from None
        if value is not None and value not in f.metadata["range"]:
            raise ConfigError(f"{dotted}{name}={_shown(raw)}: must be {_kind(f)} "
                              f"{f.metadata['range']}")


def validate_config(cfg: DictConfig, schema: dict[str, type]) -> None:
    """Check every section of ``schema`` (``""``: the top level) that ``cfg`` has."""
    for prefix, section in schema.items():
        node = cfg if not prefix else OmegaConf.select(cfg, prefix)
        if isinstance(node, DictConfig):
            validate_section(node, section, prefix)


def check_read_keys(cfg: DictConfig, section: str, parameters: set[str],
                    read_elsewhere: tuple[str, ...] = ("name", "num_classes")) -> None:
    """Raise :class:`ConfigError` for a key of ``cfg.<section>`` that neither its target takes
    (``parameters``), nor other code or groups read (``read_elsewhere``: the collection's name,
    and its class count for ``loss=supervised``), nor another key reads by
    interpolation (``${..key}`` within the section, ``${<section>.key}`` anywhere): a target
    that accepts the section's other keys would otherwise ignore a misspelt one."""
    node = OmegaConf.select(cfg, section)
    inside = OmegaConf.to_yaml(node, resolve=False)
    everywhere = OmegaConf.to_yaml(cfg, resolve=False)
    for key in node:
        if key == "_target_" or key in parameters or key in read_elsewhere:
            continue
        if (f"${{..{key}}}" not in inside and f"${{.{key}}}" not in inside
                and f"${{{section}.{key}}}" not in everywhere):
            raise ConfigError(f"{section}.{key}: not a setting of this {section} config "
                              f"(its target takes {', '.join(sorted(parameters))}; other keys "
                              "are read by its train / eval entries)")


def _first_difference(stored: Any, current: Any, where: str) -> tuple[str, Any, Any] | None:
    if isinstance(stored, dict) and isinstance(current, dict):
        for key in sorted(set(stored) | set(current), key=lambda k: (k != "_target_", str(k))):
            found = _first_difference(stored.get(key), current.get(key), f"{where}.{key}")
            if found:
                return found
        return None
    if isinstance(stored, list | tuple) and isinstance(current, list | tuple):
        stored, current = list(stored), list(current)
    return None if stored == current else (where, stored, current)


# the stored settings a resumed run must share (checkpoint key -> the option users type)
RESUME_SETTINGS = {"backbone": "backbone", "attention": "attention", "pooling": "pooling",
                   "num_points": "data.num_points"}


def resume_mismatch(stored: dict, current: dict) -> str | None:
    """How the settings of a resumed run differ from its checkpoint's, or ``None``.

    ``stored``: the checkpoint's ``["distinct"]["config"]``; ``current``: the same settings
    of this run (:func:`distinct.train.checkpoint_config`). Keys the checkpoint lacks are
    not compared.
    """
    for key, option in RESUME_SETTINGS.items():
        if key not in stored or key not in current:
            continue
        found = _first_difference(stored[key], current[key], option)
        if found:
            where, old, new = found
            if where.endswith("._target_"):
                where = where.removesuffix("._target_")
            return (f"{where} differs: the checkpoint has {old!r}, this run {new!r}; resume "
                    "with the checkpoint's setting or start a new run")
    return None
