# PointNet++ MSG (multi-scale grouping) with feature propagation back to every point
_target_: distinct.models.backbones.PointNet2MSGBackbone
out_channels: 128          # M
sample_ratios: [0.5, 0.125]
radii: [[0.1, 0.2, 0.4], [0.2, 0.4, 0.8]]
num_neighbors: [[16, 32, 64], [16, 32, 64]]
mlps:
  - [[32, 32, 64], [64, 64, 128], [64, 96, 128]]
  - [[64, 64, 128], [128, 128, 256], [128, 128, 256]]
global_mlp: [256, 512, 1024]
fp_mlps: [[256, 256], [256, 128], [128, 128]]
normalize_xyz: false
head: bn_relu
bn_momentum: 0.1
fps_start: farthest_from_centroid
xyz_skip: true
