# d = distance to the other clusters' shapes minus to the own cluster's (aligned collections
# whose shapes share a frame, e.g. the synthetic families; docs/method.md), smoothed over
# each point's 16 nearest neighbours; the network's d is reported beside it.
rule: geometric_contrast
reduce: max                # the network read-out reported beside it: max | top3 | l2 | mean | contrast
passes: 8                  # views averaged (rotated about up_axis, fresh subsets of the pool)
smooth_k: 16               # neighbours each point's score is averaged over
view_points: ${data.num_points}  # points per view (null: the whole pool)
up_axis: 2
temperature: 0.0
