# @package _global_
# ModelNet10 (PointNet HDF5 files): python train.py preset=modelnet10
defaults:
  - override /data: modelnet10
  - override /scoring: network_contrast  # real shapes: the measured best d (docs/RESULTS.md)
num_clusters: 10
trainer:
  max_epochs: 30
