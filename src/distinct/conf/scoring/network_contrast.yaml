# The network's refined features projected on the direction of the shape's own cluster
# centroid minus the mean of the others (each point's share of the cluster margin), averaged
# over 8 views rotated about the up axis and over each point's 64 nearest neighbours. On real
# shapes it is far more stable under resampling and rotation than the paper's max and marks
# regions, not points (docs/RESULTS.md, "d on real shapes").
rule: network
reduce: contrast
passes: 8
smooth_k: 64
view_points: ${data.num_points}
up_axis: 2
temperature: 0.07          # toward each cluster by the model's cluster softmax (0: the nearest)
