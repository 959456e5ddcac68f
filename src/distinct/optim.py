"""Optimisation: the authors' staircase exponential decay with a floor, and our modules' optimizer config."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Iterable

from torch.optim import Optimizer
from torch.optim.lr_scheduler import LambdaLR


def staircase_decay_factor(
    step: int, samples_per_step: int, decay_samples: int, decay_rate: float, min_factor: float
) -> float:
    """``max(decay_rate ** floor(step * samples_per_step / decay_samples), min_factor)``."""
    return max(decay_rate ** math.floor(step * samples_per_step / decay_samples), min_factor)


def staircase_exponential_decay(
    optimizer: Optimizer,
    samples_per_step: int,
    decay_samples: int = 200_000,
    decay_rate: float = 0.7,
    min_lr: float = 1e-5,
) -> LambdaLR:
    """x``decay_rate`` every ``decay_samples`` training samples, floored at ``min_lr``.

    Step it once per optimiser step (Lightning ``interval: step``).
    """
    base = optimizer.param_groups[0]["lr"]
    min_factor = min_lr / base if base > 0 else 0.0
    return LambdaLR(
        optimizer,
        lambda step: staircase_decay_factor(
            step, samples_per_step, decay_samples, decay_rate, min_factor
        ),
    )


def decay_over_run(optimizer: Optimizer, total_steps: int, final_factor: float = 0.03,
                   ) -> LambdaLR:
    """Exponential decay to ``final_factor`` x the initial rate at the run's last step:
    ``final_factor ** (step / total_steps)``. A schedule in run time, not in samples, so a
    collection of 100 shapes and one of 10,000 both end their run with settled clusters.
    """
    if not 0 < final_factor <= 1:
        raise ValueError(f"scheduler.final_factor must be in (0, 1], got {final_factor}")
    steps = max(1, int(total_steps))
    return LambdaLR(optimizer, lambda step: final_factor ** (min(step, steps) / steps))


def _wants_total_steps(factory: Callable) -> bool:
    func = getattr(factory, "func", factory)
    try:
        return "total_steps" in inspect.signature(func).parameters
    except (TypeError, ValueError):
        return False


def lightning_optimizers(params: Iterable, optimizer_factory: Callable[..., Optimizer],
                         scheduler_factory: Callable[..., object] | None = None,
                         total_steps: int | None = None) -> dict:
    """``configure_optimizers`` of our LightningModules: the optimizer over ``params`` and,
    when given, its scheduler stepped once per optimiser step (a scheduler with a
    ``total_steps`` argument gets the run's number of optimiser steps)."""
    optimizer = optimizer_factory(params=params)
    if scheduler_factory is None:
        return {"optimizer": optimizer}
    kwargs = {"total_steps": total_steps} if _wants_total_steps(scheduler_factory) else {}
    if kwargs and total_steps is None:
        raise ValueError("this scheduler needs the run's number of steps (total_steps)")
    return {"optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler_factory(optimizer, **kwargs),
                             "interval": "step"}}


def run_steps(module) -> int | None:
    """The attached trainer's number of optimiser steps for the whole run, if it has one."""
    trainer = getattr(module, "_trainer", None)
    if trainer is None:
        return None
    try:
        steps = trainer.estimated_stepping_batches
    except Exception:  # noqa: BLE001 - no datamodule/loop yet: the caller decides
        return None
    return int(steps) if math.isfinite(steps) else None
