# w/o attention: F_r = F
_target_: distinct.models.attention.NoAttention
