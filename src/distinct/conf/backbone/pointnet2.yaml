# PointNet++ SSG with feature propagation back to every point
_target_: distinct.models.backbones.PointNet2SSGBackbone
out_channels: 128          # M
sample_ratios: [0.5, 0.125]   # of N: 512 and 128 centres at N = 1024
radii: [0.2, 0.4]
num_neighbors: [32, 64]
mlps: [[64, 64, 128], [128, 128, 256]]
global_mlp: [256, 512, 1024]
fp_mlps: [[256, 256], [256, 128], [128, 128]]
normalize_xyz: false
head: bn_relu              # bn_relu | elu_bn (signed, the authors' decoder) | linear
bn_momentum: 0.1
fps_start: farthest_from_centroid   # deterministic and permutation invariant
xyz_skip: true             # feed absolute xyz to the last feature-propagation layer
