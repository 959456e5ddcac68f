# PointNet (segmentation style, no T-Nets): per-point + global max-pooled features
_target_: distinct.models.backbones.PointNetBackbone
out_channels: 128          # M
local_mlp: [64, 64]
global_mlp: [64, 128, 1024]
seg_mlp: [512, 256]
head: bn_relu              # bn_relu | elu_bn (signed, the authors' decoder) | linear
bn_momentum: 0.1
