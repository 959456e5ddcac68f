"""Train-step and inference time per backbone, against a naive PointNet++ port.

    flock /tmp/distinct-cpu.lock python benchmarks/bench_train.py [--quick] [--bf16]
        [--batch 8] [--points 1024 2048] [--backbones pointnet2 ...] [--repeats 5]

A train step is forward + backward + Adam on a (batch, points, 3) batch of unit-sphere
clouds with a mean-square loss on the per-point features (the backbone is >90% of a
DistinctNet step).  Inference is an eval-mode ``inference_mode`` forward at batch 1 and 32.
Every row is one JSON line with ``ms_per_cloud``; PointNet++ SSG configs also run the naive
port of ``naive_reference.py`` (Conv2d layout, ops inside autograd, python-loop FPS,
sort-based ball query) on the same clouds in the same process and report
``naive_ms_per_cloud`` and ``speedup``.  ``variant=torch_ops`` is distinct's model with the
torch implementation of the point ops forced on the CPU (what the KD-tree/fpsample path
saves); ``variant=bf16`` is the step under ``torch.autocast("cpu", torch.bfloat16)``.
"""

from __future__ import annotations

import argparse
import contextlib

import _common
import torch
from _common import emit, machine, median_time, unit_clouds
from bench_backbones import build
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from naive_reference import NaivePointNet2SSG
from omegaconf import OmegaConf

from distinct import ops

CONF = _common.ROOT / "conf"
SSG_TARGET = "distinct.models.backbones.PointNet2SSGBackbone"


def backbone_config(name: str) -> dict:
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"backbone={name}", "paths.output_dir=."])
    return OmegaConf.to_container(cfg.backbone, resolve=True)


def naive_for(name: str) -> torch.nn.Module | None:
    """The naive port with the same widths, for PointNet++ SSG configs; else None."""
    cfg = backbone_config(name)
    if cfg.get("_target_") != SSG_TARGET:
        return None
    return NaivePointNet2SSG(**{k: v for k, v in cfg.items() if k != "_target_"})


def autocast(bf16: bool):
    return torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()


def train_step_ms(model: torch.nn.Module, x: torch.Tensor, repeats: int,
                  bf16: bool = False) -> float:
    model.train()
    opt = torch.optim.Adam(model.parameters())

    def step() -> None:
        with autocast(bf16):
            loss = model(x).float().square().mean()
        loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    return median_time(step, repeats) / x.shape[0] * 1e3


def inference_ms(model: torch.nn.Module, x: torch.Tensor, repeats: int) -> float:
    model.eval()

    def fwd() -> None:
        with torch.inference_mode():
            model(x)

    return median_time(fwd, repeats) / x.shape[0] * 1e3


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test")
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--points", type=int, nargs="+", default=[1024, 2048])
    parser.add_argument("--infer-points", type=int, default=2048)
    parser.add_argument("--infer-batches", type=int, nargs="+", default=[1, 32])
    parser.add_argument("--backbones", nargs="*", default=None,
                        help="backbone config names (default: every conf/backbone/*.yaml)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--bf16", action="store_true", help="also time bf16 autocast steps")
    parser.add_argument("--no-naive", action="store_true", help="skip the naive port")
    args = parser.parse_args(argv)
    names = args.backbones or sorted(p.stem for p in (CONF / "backbone").glob("*.yaml"))
    if args.quick:
        args.batch, args.points, args.repeats = 2, [256], 1
        args.infer_points, args.infer_batches = 256, [1, 2]
        names = args.backbones or ["pointnet", "pointnet2_local"]
    torch.manual_seed(0)
    machine("train")
    for name in names:
        model = build(name)
        naive = None if args.no_naive else naive_for(name)
        params = sum(p.numel() for p in model.parameters())
        for points in args.points:
            x = unit_clouds(args.batch, points)
            ms = train_step_ms(model, x, args.repeats)
            row = dict(bench="train_step", backbone=name, points=points, batch=args.batch,
                       params=params, ms_per_cloud=ms)
            if naive is not None:
                naive_ms = train_step_ms(naive, x, max(1, args.repeats // 2))
                row.update(naive_ms_per_cloud=naive_ms, speedup=naive_ms / ms)
            emit(**row)
            if name.startswith("pointnet2"):
                with ops.use_backend("torch"):
                    torch_ms = train_step_ms(model, x, args.repeats)
                emit(bench="train_step", backbone=name, points=points, batch=args.batch,
                     variant="torch_ops", ms_per_cloud=torch_ms, ratio_to_default=torch_ms / ms)
            if args.bf16:
                bf_ms = train_step_ms(model, x, args.repeats, bf16=True)
                emit(bench="train_step", backbone=name, points=points, batch=args.batch,
                     variant="bf16", ms_per_cloud=bf_ms, speedup_vs_fp32=ms / bf_ms)
        for batch in args.infer_batches:
            x = unit_clouds(batch, args.infer_points, seed=1)
            ms = inference_ms(model, x, args.repeats)
            row = dict(bench="inference", backbone=name, points=args.infer_points, batch=batch,
                       ms_per_cloud=ms)
            if naive is not None:
                naive_ms = inference_ms(naive, x, max(1, args.repeats // 2))
                row.update(naive_ms_per_cloud=naive_ms, speedup=naive_ms / ms)
            emit(**row)


if __name__ == "__main__":
    main()
