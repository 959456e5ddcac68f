# @package _global_
# Your own folder of meshes: python train.py preset=meshes data.root=<folder> num_clusters=<C>
# The settings measured best on folders (docs/RESULTS.md, "Your own collection" and "Does a
# folder have types?"): the read-out that marks the parts types differ in, the backbone that
# finds types differing in small parts, a learning rate that decays over the run so the
# clusters settle, and first clusters from aligned parts (first_clusters=aligned_parts: held
# while they pass their test, else the run starts from the authors' random bank). Shapes keep
# their proportions (data.scale_axes=false): scaled per axis, d marks the parts types differ
# in less well.
defaults:
  - override /data: meshes
  - override /scoring: network_mean
  - override /backbone: pointnet2_local
  - override /first_clusters: aligned_parts
  - override /scheduler: run_decay
num_clusters: 8            # set it to the number of types you expect
trainer:
  max_epochs: 40
