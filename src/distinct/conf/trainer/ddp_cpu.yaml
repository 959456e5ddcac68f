# Two-process data parallel on CPU (gloo): tests and debugging DDP without GPUs.
# Each rank trains on its shard of the shapes and embeds its shard of the memory bank;
# rank 0 clusters the gathered bank and broadcasts the clusters.
defaults:
  - default
  - _self_
accelerator: cpu
devices: 2
strategy: ddp
