# DGCNN (Wang et al. 2019) segmentation style: EdgeConv on a k-NN graph recomputed in feature
# space per block, global max-pooled embedding, per-point MLP and head.
_target_: distinct.models.backbones.DGCNNBackbone
out_channels: 128          # M
num_neighbors: 20          # k of every graph (the point itself included)
edge_mlps: [[64, 64], [64, 64], [64]]
emb_channels: 1024         # global feature (max over points)
seg_mlp: [256, 256, 128]
head: bn_relu              # bn_relu | elu_bn (signed, the authors' decoder) | linear
bn_momentum: 0.1
negative_slope: 0.2        # LeakyReLU
