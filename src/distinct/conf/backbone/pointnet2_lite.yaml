# PointNet++ SSG at CPU-friendly widths (about 0.49 M parameters; step times against the
# other backbones: docs/performance.md).
defaults:
  - pointnet2
  - _self_
num_neighbors: [16, 32]
mlps: [[32, 32, 64], [64, 64, 128]]
global_mlp: [128, 256, 512]
fp_mlps: [[256, 128], [128, 128], [128, 128]]
