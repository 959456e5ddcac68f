# PointCNN (Li et al. 2018) as in the paper's code: X-Conv encoder with query-ball
# neighbourhoods, 3-NN interpolation decoder (no X-Conv there). 447,416 parameters at M = 128
# (480,957 with CBAM: the paper's 0.48 M).
_target_: distinct.models.backbones.PointCNNBackbone
out_channels: 128                  # M: width of the last decoder layer
sample_ratios: [0.5, 0.125, 0.03125, 0.0078125]  # P = N/2, N/8, N/32, N/128
channels: [32, 64, 128, 256]       # C per X-Conv level
radii: [0.1, 0.2, 0.3, 0.4]        # query-ball radius per level (unit-sphere clouds)
num_neighbors: [16, 16, 16, 16]    # K; fewer inside the ball: padded with the nearest point
lifted_channels: [16, 8, 16, 32]   # C_delta: C1//2, C1//4, C2//4, C3//4 (null: these rules)
depth_multipliers: [4, 2, 2, 2]    # 4, then ceil(C_l / C_{l-1}) (null: these rules)
decoder_channels: [256, 256, 128]  # 1x1 convs after each interpolation; then out_channels
use_covariance: true               # input features: 9-value neighbourhood covariance; false: xyz only
covariance_radius: 0.1
covariance_neighbors: 16
with_x_transform: true             # false: the PointCNN paper's "w/o X" ablation
bn_momentum: 0.1                   # the code's TF decay 0.99 is momentum 0.01
fps_start: farthest_from_centroid  # deterministic and permutation invariant
