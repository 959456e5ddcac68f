# Channel-spatial attention as in the authors' code (every layer Linear -> BN -> ReLU).
_target_: distinct.models.attention.CBAMAttention
channels: ${backbone.out_channels}
final_relu: true           # false: textbook CBAM with signed logits
bn_momentum: 0.1
