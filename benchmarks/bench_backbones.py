"""Train-step time of every backbone config (every conf/backbone/*.yaml), in one process on
the same clouds.

    python benchmarks/bench_backbones.py [--batch 8] [--points 1024] [--repeats 3]

A step is forward + backward + Adam on a (batch, points, 3) batch of unit-sphere clouds
(``--batch 48`` is one step of the default: 16 anchors x anchor/positive/negative).
The loss is a fixed random projection of the output (not its mean square, which a final
train-mode BatchNorm such as PointCNN's makes nearly constant). Prints the parameter count,
the median ms per cloud and the ratio to the fastest config.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate

CONF = Path(__file__).resolve().parents[1] / "conf"


def build(name: str) -> torch.nn.Module:
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"backbone={name}", "paths.output_dir=."])
    return instantiate(cfg.backbone)


def step_time(model: torch.nn.Module, x: torch.Tensor, repeats: int) -> float:
    opt = torch.optim.Adam(model.parameters())
    weight = None
    times = []
    for i in range(repeats + 1):  # the first step warms up allocators and caches
        t0 = time.perf_counter()
        out = model(x)
        if weight is None:
            weight = torch.randn(out.shape, generator=torch.Generator().manual_seed(0))
        (out * weight).sum().backward()
        opt.step()
        opt.zero_grad(set_to_none=True)
        if i:
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--points", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--configs", nargs="*", default=None)
    args = parser.parse_args()
    names = args.configs or sorted(p.stem for p in (CONF / "backbone").glob("*.yaml"))
    torch.manual_seed(0)
    x = torch.randn(args.batch, args.points, 3)
    x = x / x.norm(dim=-1, keepdim=True).amax(dim=1, keepdim=True)
    rows = []
    for name in names:
        model = build(name).train()
        params = sum(p.numel() for p in model.parameters())
        rows.append((name, params, step_time(model, x, args.repeats) / args.batch * 1e3))
    fastest = min(r[2] for r in rows)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"batch {args.batch} x {args.points} points, median of {args.repeats}")
    print(f"{'backbone':16s} {'params':>10s} {'ms/cloud':>9s} {'x fastest':>9s}")
    for name, params, ms in rows:
        print(f"{name:16s} {params:10,d} {ms:9.1f} {ms / fastest:9.2f}")


if __name__ == "__main__":
    main()
