"""The downsampling-classification test (paper 4.2, Table 1).

From each test cloud keep n points chosen by an importance provider and classify the
reduced cloud with the supervised reference classifier; better importance keeps accuracy
up at small n.

Selection rules (the paper says only "probability to preserve a point based on its
importance"; its code for this test is not public):

``proportional`` (default)
    n sequential draws without replacement, each picking a remaining point with probability
    proportional to its importance (Plackett-Luce / successive sampling). Implemented
    exactly with Efraimidis-Spirakis keys ``log(u) / w`` (top n). Points of importance 0
    come only after every positive one, uniformly at random.
``top``
    the n points of highest importance (ties in random order): a deterministic variant,
    and the rule of ``fps`` (its importance is the FPS order).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch


def proportional_keys(importance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Efraimidis-Spirakis keys: the top n are a weighted sample without replacement."""
    w = np.asarray(importance, dtype=np.float64)
    u = rng.random(w.shape)
    with np.errstate(divide="ignore"):
        keys = np.log(np.maximum(u, 1e-300)) / w  # w = 0 -> -inf
    # zero-weight points: after all positive ones, in uniformly random order
    return np.where(w > 0, keys, -1e300 * (1.0 + u))


def top_keys(importance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Keys that rank by importance, ties broken at random."""
    w = np.asarray(importance, dtype=np.float64)
    order = np.lexsort((rng.random(w.shape), w), axis=-1)  # ascending by w, then noise
    ranks = np.empty_like(order)
    np.put_along_axis(ranks, order, np.arange(w.shape[-1])[None].repeat(len(w), 0), axis=-1)
    return ranks.astype(np.float64)


RULES: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    "proportional": proportional_keys,
    "top": top_keys,
}


def select_points(importance: np.ndarray, n: int, rng: np.random.Generator,
                  rule: str = "proportional") -> np.ndarray:
    """Indices (B, n) of n distinct points per cloud chosen from importance (B, N)."""
    importance = np.atleast_2d(np.asarray(importance, dtype=np.float64))
    if rule not in RULES:
        raise ValueError(f"downsampling rule must be one of {sorted(RULES)}, got {rule!r}")
    num = importance.shape[-1]
    if not 1 <= n <= num:
        raise ValueError(f"cannot keep n={n} of {num} points")
    if not np.isfinite(importance).all() or (importance < 0).any():
        raise ValueError("importance must be finite and >= 0")
    keys = RULES[rule](importance, rng)
    return np.argpartition(-keys, n - 1, axis=-1)[:, :n]


@torch.no_grad()
def classify(net: torch.nn.Module, points: np.ndarray, batch_size: int = 64,
             device: str | torch.device = "cpu") -> np.ndarray:
    """Predicted class of every (B, N, 3) cloud."""
    net.eval()
    out = []
    for s in range(0, len(points), batch_size):
        chunk = torch.as_tensor(points[s:s + batch_size], dtype=torch.float32, device=device)
        out.append(net(chunk).argmax(1).cpu().numpy())
    return np.concatenate(out)


def downsample_accuracy(net: torch.nn.Module, points: np.ndarray, labels: np.ndarray,
                        importance: np.ndarray, sizes: list[int], seed: int,
                        rule: str = "proportional", batch_size: int = 64,
                        device: str | torch.device = "cpu") -> dict[int, float]:
    """Accuracy of ``net`` on the clouds reduced to each n in ``sizes`` (one draw per n)."""
    result = {}
    for n in sizes:
        rng = np.random.default_rng((seed, n))
        idx = select_points(importance, n, rng, rule)
        kept = np.take_along_axis(points, idx[..., None], axis=1)
        result[int(n)] = float((classify(net, kept, batch_size, device) == labels).mean())
    return result
