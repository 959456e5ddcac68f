"""Optimisation: the authors' staircase exponential decay with a floor, and our modules' optimizer config."""

from __future__ import annotations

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


def lightning_optimizers(params: Iterable, optimizer_factory: Callable[..., Optimizer],
                         scheduler_factory: Callable[[Optimizer], object] | None = None) -> dict:
    """``configure_optimizers`` of our LightningModules: the optimizer over ``params`` and,
    when given, its scheduler stepped once per optimiser step."""
    optimizer = optimizer_factory(params=params)
    if scheduler_factory is None:
        return {"optimizer": optimizer}
    return {"optimizer": optimizer,
            "lr_scheduler": {"scheduler": scheduler_factory(optimizer), "interval": "step"}}
