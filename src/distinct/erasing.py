"""Erasing the network's own most distinctive region from training clouds.

A network trained to tell two types apart leans on the one region that separates them most
easily (the wings of planes that differ in wing vs rear engines) and its d then marks that
region on both types, not the parts each type has and the other lacks. Erasing the region it
currently scores highest from a share of the anchor clouds (the positive stays whole, so the
contrastive term ties the erased cloud to the intact one) makes it learn the other
differences too: the remedy of weakly supervised localisation for class-activation maps that
cover only the most discriminative part (Singh & Lee 2017, "Hide-and-Seek"; Zhang et al.
2018, "Adversarial Complementary Learning").
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from distinct.distinctiveness import reduce_mean


class TopRegionErasing:
    """Replace the highest-scoring points of some clouds by copies of their other points.

    Args:
        prob: share of the clouds erased (each independently).
        fraction: share of a cloud's points erased: those with the largest mean over the
            refined channels (the ``reduce=mean`` read-out) of an inference-mode pass.
    """

    def __init__(self, prob: float = 0.5, fraction: float = 0.2) -> None:
        if not 0.0 <= float(prob) <= 1.0:
            raise ValueError(f"erasing.prob must be in [0, 1], got {prob!r}")
        if not 0.0 < float(fraction) < 1.0:
            raise ValueError(f"erasing.fraction must be in (0, 1), got {fraction!r}")
        self.prob, self.fraction = float(prob), float(fraction)

    @torch.no_grad()
    def scores(self, net: nn.Module, clouds: Tensor) -> Tensor:
        """(B, N) mean refined channel of each point, from an eval-mode pass (BatchNorm
        running statistics are neither used from nor written to this batch)."""
        was_training = net.training
        net.eval()
        try:
            return reduce_mean(net(clouds)["refined"].float())
        finally:
            net.train(was_training)

    def __call__(self, net: nn.Module, clouds: Tensor,
                 generator: torch.Generator | None = None) -> Tensor:
        """(B, N, 3) clouds with the top ``fraction`` of points of a random ``prob`` share of
        them replaced by random kept points of the same cloud (the point count stays N)."""
        b, n, _ = clouds.shape
        erase = torch.rand(b, generator=generator, device=clouds.device) < self.prob
        num_erased = int(round(self.fraction * n))
        if not bool(erase.any()) or num_erased == 0:
            return clouds
        chosen = clouds[erase]
        order = self.scores(net, chosen).argsort(dim=1, descending=True)  # (E, N)
        kept = order[:, num_erased:]
        picks = torch.randint(0, n - num_erased, (len(chosen), num_erased),
                              generator=generator, device=clouds.device)
        fill = torch.gather(kept, 1, picks)
        index = torch.cat([kept, fill], dim=1)  # every erased slot refilled by a kept point
        out = clouds.clone()
        out[erase] = torch.gather(chosen, 1, index[..., None].expand(-1, -1, 3))
        return out
