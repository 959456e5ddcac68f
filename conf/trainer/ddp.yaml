# Multi-GPU data parallel; every rank refreshes the same bank from the same weights.
defaults:
  - default
  - _self_
accelerator: gpu
devices: -1
strategy: ddp
sync_batchnorm: true
