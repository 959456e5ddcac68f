"""Erasing the network's own most distinctive region from training clouds.

A network trained to tell two types apart leans on the one region that separates them most
easily (the wings of planes that differ in wing vs rear engines) and its d then marks that
region on both types, not the parts each type has and the other lacks. Erasing the region it
currently scores highest from a share of the anchor clouds (the positive stays whole, so the
contrastive term ties the erased cloud to the intact one) makes it learn the other
differences too: the remedy of weakly supervised localisation for class-activation maps that
cover only the most discriminative part (Singh & Lee 2017, "Hide-and-Seek"; Zhang et al.
2018, "Adversarial Complementary Learning").

:class:`LocalCrop` hides everything but one random neighbourhood instead, so that every
region that tells the types apart has to do so on its own (the local views of
multi-crop self-supervision).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from distinct.distinctiveness import reduce_mean
from distinct.ops import gather_points, knn


def _checked(prob: float, fraction: float, group: str) -> tuple[float, float]:
    """``(prob, fraction)`` as floats, or a ValueError naming the bad key of ``group``."""
    if not 0.0 <= float(prob) <= 1.0:
        raise ValueError(f"{group}.prob must be in [0, 1], got {prob!r}")
    if not 0.0 < float(fraction) < 1.0:
        raise ValueError(f"{group}.fraction must be in (0, 1), got {fraction!r}")
    return float(prob), float(fraction)


def _refill(clouds: Tensor, selected: Tensor, kept: Tensor,
            generator: torch.Generator | None) -> Tensor:
    """``clouds`` with each ``selected`` cloud cut down to its points ``kept`` (E, K) and
    refilled to N points by random copies of them."""
    n = clouds.shape[1]
    e, k = kept.shape
    picks = torch.randint(0, k, (e, n - k), generator=generator, device=clouds.device)
    index = torch.cat([kept, torch.gather(kept, 1, picks)], dim=1)
    out = clouds.clone()
    out[selected] = gather_points(clouds[selected], index)
    return out


class TopRegionErasing:
    """Replace the highest-scoring points of some clouds by copies of their other points.

    Args:
        prob: share of the clouds erased (each independently).
        fraction: share of a cloud's points erased: those with the largest mean over the
            refined channels (the ``reduce=mean`` read-out) of an inference-mode pass.
        start_epoch: the first epoch (0-based) whose steps erase; before it the anchors stay
            whole, so the network can first learn the cue that clusters the shapes.
        require_evidence: erase a cloud only where the network (an eval-mode pass) still
            puts the erased cloud nearest its anchor's cluster centroid; a cloud whose one cue
            was the erased region stays whole, so a pair that differs in one part is not
            trained on clouds with nothing left to tell it by.
    """

    def __init__(self, prob: float = 0.5, fraction: float = 0.2, start_epoch: int = 0,
                 require_evidence: bool = False) -> None:
        self.prob, self.fraction = _checked(prob, fraction, "erasing")
        if isinstance(start_epoch, bool) or int(start_epoch) != start_epoch or start_epoch < 0:
            raise ValueError(f"erasing.start_epoch must be an integer >= 0, got {start_epoch!r}")
        if not isinstance(require_evidence, bool):
            raise ValueError(f"erasing.require_evidence must be true or false, got "
                             f"{require_evidence!r}")
        self.start_epoch = int(start_epoch)
        self.require_evidence = require_evidence
        self.kept_share: float | None = None  # share of the last call's erased clouds kept

    def active(self, epoch: int) -> bool:
        """Whether the steps of ``epoch`` erase."""
        return epoch >= self.start_epoch

    @staticmethod
    @torch.no_grad()
    def _eval_pass(net: nn.Module, clouds: Tensor) -> dict[str, Tensor]:
        """The network's outputs from an eval-mode pass (BatchNorm running statistics are
        neither used from nor written to this batch)."""
        was_training = net.training
        net.eval()
        try:
            return net(clouds)
        finally:
            net.train(was_training)

    def scores(self, net: nn.Module, clouds: Tensor) -> Tensor:
        """(B, N) mean refined channel of each point, from an eval-mode pass."""
        return reduce_mean(self._eval_pass(net, clouds)["refined"].float())

    def __call__(self, net: nn.Module, clouds: Tensor,
                 generator: torch.Generator | None = None, centroids: Tensor | None = None,
                 clusters: Tensor | None = None) -> Tensor:
        """(B, N, 3) clouds with the top ``fraction`` of points of a random ``prob`` share of
        them replaced by random kept points of the same cloud (the point count stays N).

        With ``require_evidence``, ``centroids`` (C, M) and the clouds' ``clusters`` (B,)
        decide which erased clouds are kept (see the class)."""
        self.kept_share = None  # a call that erases nothing reports nothing
        b, n, _ = clouds.shape
        erase = torch.rand(b, generator=generator, device=clouds.device) < self.prob
        num_erased = int(round(self.fraction * n))
        if not bool(erase.any()) or num_erased == 0:
            return clouds
        order = self.scores(net, clouds[erase]).argsort(dim=1, descending=True)  # (E, N)
        out = _refill(clouds, erase, order[:, num_erased:], generator)
        if self.require_evidence:
            if centroids is None or clusters is None:
                raise ValueError("erasing.require_evidence needs the cluster centroids and "
                                 "the clouds' clusters")
            g = self._eval_pass(net, out[erase])["g"].float()
            kept = (g @ centroids.to(g).t()).argmax(dim=1) == clusters[erase]
            self.kept_share = float(kept.float().mean())
            rows = erase.nonzero()[:, 0][~kept]
            out[rows] = clouds[rows]
        return out


class LocalCrop:
    """Keep only the points nearest a random point of some clouds, refilled to N by copies.

    Args:
        prob: share of the clouds cropped (each independently).
        fraction: share of a cloud's points kept: the nearest to a uniformly drawn point of
            the cloud (Euclidean), so the crop is a ball-like neighbourhood.
    """

    def __init__(self, prob: float = 0.5, fraction: float = 0.4) -> None:
        self.prob, self.fraction = _checked(prob, fraction, "local_views")

    def __call__(self, net: nn.Module, clouds: Tensor,
                 generator: torch.Generator | None = None) -> Tensor:
        """(B, N, 3) clouds with a random ``prob`` share of them cut down to the
        ``fraction`` of points nearest a random point of theirs (the point count stays N;
        ``net`` is not used)."""
        b, n, _ = clouds.shape
        crop = torch.rand(b, generator=generator, device=clouds.device) < self.prob
        num_kept = max(1, int(round(self.fraction * n)))
        if not bool(crop.any()):
            return clouds
        chosen = clouds[crop]
        centre = torch.randint(0, n, (len(chosen),), generator=generator, device=clouds.device)
        centres = gather_points(chosen, centre[:, None])  # (E, 1, 3)
        kept = knn(centres, chosen, num_kept, backend="torch")[1][:, 0]  # (E, K)
        return _refill(clouds, crop, kept, generator)
