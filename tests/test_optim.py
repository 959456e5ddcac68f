"""Learning-rate schedules: the run-length decay, hand-computed."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from distinct.optim import decay_over_run, lightning_optimizers


def test_decay_over_run_reaches_the_final_factor_at_the_last_step():
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.SGD([p], lr=0.5)
    sched = decay_over_run(opt, total_steps=10, final_factor=0.04)
    rates = []
    for _ in range(12):
        rates.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    np.testing.assert_allclose(rates[:11], [0.5 * 0.04 ** (s / 10) for s in range(11)])
    assert rates[11] == pytest.approx(0.5 * 0.04)  # held after the last step
    cfg = lightning_optimizers([p], functools.partial(torch.optim.SGD, lr=0.5),
                               functools.partial(decay_over_run, final_factor=0.5),
                               total_steps=4)
    assert cfg["lr_scheduler"]["scheduler"].lr_lambdas[0](4) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="total_steps"):
        lightning_optimizers([p], functools.partial(torch.optim.SGD, lr=0.5),
                             functools.partial(decay_over_run), total_steps=None)
    with pytest.raises(ValueError, match="final_factor"):
        decay_over_run(opt, 10, final_factor=0)
