# Keep only a random neighbourhood (the nearest 40 % of points to a random point) of half of
# the anchor clouds, so every region that tells the types apart must do so alone
# (distinct.erasing)
_target_: distinct.erasing.LocalCrop
prob: 0.5
fraction: 0.4
