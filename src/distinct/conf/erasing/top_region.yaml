# Take the points the network currently scores highest (mean over the refined channels) out
# of half of the anchor clouds, so it learns every part that tells the types apart, not only
# the easiest one (distinct.erasing)
_target_: distinct.erasing.TopRegionErasing
prob: 0.5
fraction: 0.2
start_epoch: 0             # the first epoch that erases (0-based)
require_evidence: false    # true: erase only clouds the network still clusters right without
                           # the region (a pair that differs in one part keeps its clouds whole)
