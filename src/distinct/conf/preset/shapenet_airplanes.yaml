# @package _global_
# Real four- vs two-engine airplanes (ShapeNetPart, y up): python train.py preset=shapenet_airplanes
# The folder settings of preset=meshes on the two types of the paper's Fig. 8 pair
# (docs/RESULTS.md, "Real airplanes").
defaults:
  - override /data: shapenet_airplanes
  - override /scoring: network_mean
  - override /backbone: pointnet2_local
  - override /scheduler: run_decay
num_clusters: 2
trainer:
  max_epochs: 40
callbacks:
  types_check:             # a start whose clusters are not the types by epoch 20 restarts
    at_epoch: 20           # (docs/RESULTS.md, "Real airplanes")
    max_restarts: 1
    thresholds:
      cluster_silhouette: 0.9
