# The paper's rule: max over the refined channels, one pass over the cloud as given, no
# smoothing, min-max per shape.
rule: network
reduce: max
passes: 1
smooth_k: 1
view_points: null
up_axis: 2
temperature: 0.0
