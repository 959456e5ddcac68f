# Multi-GPU data parallel: each rank embeds its shard of the memory bank (all-gathered);
# rank 0 clusters it and broadcasts the clusters.
defaults:
  - default
  - _self_
accelerator: gpu
devices: -1
strategy: ddp
sync_batchnorm: true
num_nodes: 1               # >1 with hydra/launcher=slurm (hydra.launcher.nodes, same value)
