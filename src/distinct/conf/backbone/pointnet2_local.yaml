# PointNet++ SSG without the global level (features stay local: receptive field = the last
# radius, like the paper's PointCNN encoder), at CPU-friendly widths: ~0.11 M parameters, the
# fastest backbone. Without a global level d stays local: with one, every point's feature
# knows the shape's type and d spreads over the shape.
defaults:
  - pointnet2
  - _self_
sample_ratios: [0.25, 0.0625]  # 256 and 64 centres at N = 1024
radii: [0.15, 0.3]
num_neighbors: [16, 32]
mlps: [[32, 32, 64], [64, 64, 128]]
global_mlp: []                 # no global level
fp_mlps: [[128, 128], [128, 128]]
