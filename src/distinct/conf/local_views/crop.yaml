# One more cloud per anchor: the nearest 40 % of its points to a random point of it, whose g
# the cluster loss assigns to the anchor's cluster (loss.local_weight), so every region that
# tells the types apart has to do so alone (distinct.erasing.LocalCrop). Off by default: it
# helps where types differ in several parts, hurts where in one (docs/RESULTS.md)
_target_: distinct.erasing.LocalCrop
prob: 1.0
fraction: 0.4
