"""Train-step and inference time of the full network per backbone, against a naive port.

    flock /tmp/distinct-cpu.lock python benchmarks/bench_train.py [--quick] [--bf16]
        [--batch 8] [--points 1024 2048] [--backbones pointnet2 ...] [--repeats 5]
        [--threads 1] [--no-train] [--no-naive]

The timed model is the whole ``DistinctNet``: backbone + CBAM attention + pooled ``g``.  A
train step is forward + backward + Adam on a (batch, points, 3) batch of unit-sphere clouds
with a mean-square loss on the refined per-point features plus ``g``.  Inference is an
eval-mode ``inference_mode`` forward at batch 1 and 32.  Every row is one JSON line with
``ms_per_cloud`` (median).

All variants of one row run **interleaved** in this process (one step of each in turn,
``--repeats`` rounds), so load from other processes hits them alike; ``ratio`` is a
variant's time over the default's (> 1: slower than the default):

* ``default``: distinct as shipped (fused pooled layers, ``keep_freed_memory``);
* ``unfused``: the same weights through the unfused Linear -> BN -> ReLU -> amax layers
  (the code before the fused pooled layer), PointNet++ configs only;
* ``glibc_malloc``: default model with glibc's malloc defaults (mmap per large block);
* ``torch_ops``: the torch implementation of the point ops forced on the CPU (PointNet++);
* ``bf16`` (``--bf16``): the default step / forward under ``torch.autocast("cpu",
  torch.bfloat16)`` (the folded eval layers then run in bf16 without casts);
* ``unfolded`` (inference): BatchNorm applied as its own pass instead of folded into the
  Linear before it (the inference path before the folding);
* ``naive``: the naive PointNet++ SSG port of ``naive_reference.py`` (Conv2d layout, ops
  inside autograd, python-loop FPS, sort-based ball query) + the same CBAM, SSG configs;
  ``speedup`` = naive / default (on every variant's row: naive / that variant);
* ``naive_glibc`` (train steps): the naive port with glibc's malloc defaults, i.e. as its
  users run it (the process otherwise runs with distinct's ``keep_freed_memory``, which the
  ``naive`` row then borrows); ``speedup_glibc`` = naive_glibc / that row.

``triplet_step`` rows time the real training step (``DistinctModule.training_step`` with
the joint loss, backward, Adam) on ``--triplets`` triplets of clouds: the default (one
network pass over the concatenated ``3 x triplets`` clouds) against ``separate``
(``separate_passes=true``: one pass per cloud type, BatchNorm statistics per type, as the
authors' code), interleaved.

Train-step rows also carry ``gflop_per_cloud`` (the step's matrix-product and convolution
FLOPs as ``torch.utils.flop_counter`` counts them, forward + backward) and ``gflops`` (that
over the measured time), and a ``gemm_peak`` row gives the machine's float32 GEMM rate
(best of 3 products of 4096 x 4096 matrices): ``gflop_per_cloud / peak`` is the time
floor of a step if every GEMM ran at the square-matrix rate.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Callable

import _common
import torch
from _common import emit, machine, unit_clouds
from bench_backbones import build
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from naive_reference import NaivePointNet2SSG
from omegaconf import OmegaConf

from distinct import ops
from distinct.losses import JointLoss
from distinct.models import layers
from distinct.models.attention import CBAMAttention
from distinct.models.network import DistinctNet
from distinct.module import DistinctModule
from distinct.runtime import keep_freed_memory

CONF = _common.ROOT / "conf"
SSG_TARGET = "distinct.models.backbones.PointNet2SSGBackbone"


def backbone_config(name: str) -> dict:
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"backbone={name}", "paths.output_dir=."])
    return OmegaConf.to_container(cfg.backbone, resolve=True)


def network(backbone: torch.nn.Module) -> DistinctNet:
    return DistinctNet(backbone, CBAMAttention(backbone.out_channels))


def naive_for(name: str) -> torch.nn.Module | None:
    """The naive port with the same widths (+ CBAM), for PointNet++ SSG configs; else None."""
    cfg = backbone_config(name)
    if cfg.get("_target_") != SSG_TARGET:
        return None
    naive = NaivePointNet2SSG(**{k: v for k, v in cfg.items() if k != "_target_"})
    naive.out_channels = int(cfg["out_channels"])
    return network(naive)


@contextlib.contextmanager
def unfused_layers():
    """Run PointNet++ pooled last layers unfused (Linear, BN + ReLU, amax as before)."""
    fusable = layers.fusable
    layers.fusable = lambda *args: False
    try:
        yield
    finally:
        layers.fusable = fusable


@contextlib.contextmanager
def glibc_malloc():
    keep_freed_memory(False)
    try:
        yield
    finally:
        keep_freed_memory(True)


@contextlib.contextmanager
def unfolded():
    """Eval layers with a separate BatchNorm pass (the inference before the folding)."""
    fold, layers.FOLD_BATCHNORM_IN_EVAL = layers.FOLD_BATCHNORM_IN_EVAL, False
    try:
        yield
    finally:
        layers.FOLD_BATCHNORM_IN_EVAL = fold


def autocast_bf16():
    return torch.autocast("cpu", dtype=torch.bfloat16)


def train_step(net: torch.nn.Module, x: torch.Tensor, context=contextlib.nullcontext,
               bf16: bool = False) -> Callable[[], None]:
    net.train()
    opt = torch.optim.Adam(net.parameters())

    def step() -> None:
        with context(), (autocast_bf16() if bf16 else contextlib.nullcontext()):
            out = net(x)
            loss = out["refined"].float().square().mean() + out["g"].float().sum()
            loss.backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    return step


def triplet_step(net: DistinctNet, batch: dict[str, torch.Tensor], separate: bool,
                 num_clusters: int = 10) -> Callable[[], None]:
    """``DistinctModule.training_step`` + backward + Adam on a triplet batch."""
    module = DistinctModule(net, JointLoss(), torch.optim.Adam, separate_passes=separate)
    module.log = lambda *args, **kwargs: None  # no trainer attached
    gen = torch.Generator().manual_seed(0)
    centroids = torch.randn(num_clusters, net.feature_dim, generator=gen)
    centroids = torch.nn.functional.normalize(centroids, dim=1)
    module.set_clusters(centroids.numpy(), (torch.arange(len(batch["index"])) % num_clusters)
                        .numpy())
    opt = torch.optim.Adam(net.parameters())
    net.train()

    def step() -> None:
        module.training_step(batch, 0).backward()
        opt.step()
        opt.zero_grad(set_to_none=True)

    return step


def triplet_batch(triplets: int, points: int) -> dict[str, torch.Tensor]:
    clouds = unit_clouds(3 * triplets, points, seed=2).split(triplets)
    batch = dict(zip(("anchor", "positive", "negative"), clouds, strict=True))
    batch["index"] = torch.arange(triplets)
    batch["neg_index"] = (torch.arange(triplets) + 1) % triplets
    return batch


def step_gflop(step: Callable[[], None]) -> float:
    """GFLOP of one call of ``step`` (mm / addmm / bmm / conv, forward + backward)."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops() / 1e9


def gemm_peak(size: int = 4096, repeats: int = 3) -> float:
    """Seconds of the fastest of ``repeats`` float32 products of ``size x size`` matrices."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)
    return min(_timed(lambda: torch.mm(a, b)) for _ in range(repeats))


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def inference(net: torch.nn.Module, x: torch.Tensor, context=contextlib.nullcontext,
              bf16: bool = False):
    net.eval()

    def fwd() -> None:
        with context(), torch.inference_mode(), \
                (autocast_bf16() if bf16 else contextlib.nullcontext()):
            net(x)

    return fwd


def interleaved(fns: dict[str, Callable[[], None]], repeats: int,
                rewarm: frozenset = frozenset({"glibc_malloc", "naive_glibc"})
                ) -> dict[str, float]:
    """Median seconds of each fn over ``repeats`` rounds; one call of each per round.

    Every fn is called once untimed first; after a ``rewarm`` variant (one that changes
    process state such as malloc's settings) the next fn gets an untimed call again.
    """
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(max(1, repeats)):
        previous = None
        for key, fn in fns.items():
            if previous in rewarm:
                fn()
            t0 = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t0)
            previous = key
    return {k: statistics.median(v) for k, v in times.items()}


def emit_rows(bench: str, name: str, points: int, batch: int, ms: dict[str, float],
              **extra: object) -> None:
    base = ms["default"]
    row = dict(bench=bench, backbone=name, points=points, batch=batch, variant="default",
               ms_per_cloud=base, **extra)
    naives = {k: ms[k] for k in NAIVE_KEYS if k in ms}
    row.update({f"{k}_ms_per_cloud": v for k, v in naives.items()})
    row.update(_speedups(naives, base))
    emit(**row)
    for key, value in ms.items():
        if key not in ("default", *NAIVE_KEYS):
            emit(bench=bench, backbone=name, points=points, batch=batch, variant=key,
                 ms_per_cloud=value, ratio=value / base, **_speedups(naives, value))


NAIVE_KEYS = ("naive", "naive_glibc")


def _speedups(naives: dict[str, float], ms: float) -> dict[str, float]:
    """``speedup`` (naive / ms) and ``speedup_glibc`` (naive_glibc / ms), where timed."""
    names = {"naive": "speedup", "naive_glibc": "speedup_glibc"}
    return {names[k]: v / ms for k, v in naives.items()}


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
    parser.add_argument("--triplets", type=int, default=16,
                        help="triplets per triplet_step row (the data configs' batch_size)")
    parser.add_argument("--bf16", action="store_true", help="also time bf16 autocast steps")
    parser.add_argument("--no-naive", action="store_true", help="skip the naive port")
    parser.add_argument("--no-train", action="store_true", help="inference rows only")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads (default: torch's); 1 is robust to other load")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    names = args.backbones or sorted(p.stem for p in (CONF / "backbone").glob("*.yaml"))
    if args.quick:
        args.batch, args.points, args.repeats, args.triplets = 2, [256], 1, 2
        args.infer_points, args.infer_batches = 256, [1, 2]
        names = args.backbones or ["pointnet", "pointnet2_local"]
    keep_freed_memory(True)  # what train.py does (keep_freed_memory: true)
    torch.manual_seed(0)
    machine("train")
    size = 256 if args.quick else 4096
    seconds = gemm_peak(size)
    emit(bench="gemm_peak", size=size, seconds=seconds, gflops=2 * size**3 / seconds / 1e9)
    for name in names:
        net = network(build(name))
        naive = None if args.no_naive else naive_for(name)
        params = sum(p.numel() for p in net.parameters())
        pointnet2 = name.startswith("pointnet2")
        for points in [] if args.no_train else args.points:
            x = unit_clouds(args.batch, points)
            fns = {"default": train_step(net, x)}
            if pointnet2:
                fns["unfused"] = train_step(net, x, unfused_layers)
                fns["torch_ops"] = train_step(net, x, lambda: ops.use_backend("torch"))
            if args.bf16:
                fns["bf16"] = train_step(net, x, bf16=True)
            if naive is not None:
                fns["naive"] = train_step(naive, x)
                fns["naive_glibc"] = train_step(naive, x, glibc_malloc)
            fns["glibc_malloc"] = train_step(net, x, glibc_malloc)
            gflop = {k: step_gflop(fns[k]) / args.batch for k in ("default", "naive") if k in fns}
            sec = interleaved(fns, args.repeats)
            ms = {k: v / args.batch * 1e3 for k, v in sec.items()}
            extra = dict(params=params, gflop_per_cloud=gflop["default"],
                         gflops=gflop["default"] / ms["default"] * 1e3)
            if "naive" in gflop:
                extra.update(naive_gflop_per_cloud=gflop["naive"],
                             naive_gflops=gflop["naive"] / ms["naive"] * 1e3)
            emit_rows("train_step", name, points, args.batch, ms, **extra)
        if not args.no_train:
            batch = triplet_batch(args.triplets, args.points[0])
            fns = {"default": triplet_step(net, batch, separate=False),
                   "separate": triplet_step(net, batch, separate=True)}
            sec = interleaved(fns, args.repeats)
            emit_rows("triplet_step", name, args.points[0], 3 * args.triplets,
                      {k: v / (3 * args.triplets) * 1e3 for k, v in sec.items()},
                      triplets=args.triplets)
        for batch in args.infer_batches:
            x = unit_clouds(batch, args.infer_points, seed=1)
            fns = {"default": inference(net, x)}
            fns["unfolded"] = inference(net, x, unfolded)
            if args.bf16:
                fns["bf16"] = inference(net, x, bf16=True)
            if naive is not None:
                fns["naive"] = inference(naive, x)
            sec = interleaved(fns, args.repeats)
            emit_rows("inference", name, args.infer_points, batch,
                      {k: v / batch * 1e3 for k, v in sec.items()})


if __name__ == "__main__":
    main()
