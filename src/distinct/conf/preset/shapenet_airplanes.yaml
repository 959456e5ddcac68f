# @package _global_
# Real four- vs two-engine airplanes (ShapeNetPart, y up): python train.py preset=shapenet_airplanes
# The folder settings of preset=meshes on the two types of the paper's Fig. 8 pair; a start
# whose clusters no other start reproduces by epoch 20 is not continued
# (docs/RESULTS.md, "Real airplanes").
defaults:
  - override /data: shapenet_airplanes
  - override /scoring: network_mean
  - override /backbone: pointnet2_local
  - override /scheduler: run_decay
  - override /callbacks/types_check: seed_agreement
num_clusters: 2
trainer:
  max_epochs: 40
