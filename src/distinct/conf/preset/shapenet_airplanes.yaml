# @package _global_
# Real four- vs two-engine airplanes (ShapeNetPart, y up): python train.py preset=shapenet_airplanes
# The folder settings of preset=meshes on the two types of the paper's Fig. 8 pair; a start
# whose clusters separate less than silhouette 0.9 at epoch 20 restarts once
# (docs/RESULTS.md, "Real airplanes").
defaults:
  - override /data: shapenet_airplanes
  - override /scoring: network_mean
  - override /backbone: pointnet2_local
  - override /scheduler: run_decay
  - override /callbacks/types_check: silhouette_restart
num_clusters: 2
trainer:
  max_epochs: 40
