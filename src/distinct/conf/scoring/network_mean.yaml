# The mean over the network's refined channels, averaged over 8 views rotated about the up
# axis and over each point's 64 nearest neighbours: preset=meshes (how it compares with the
# cluster contrast: docs/RESULTS.md, "Your own collection").
rule: network
reduce: mean
passes: 8
smooth_k: 64
view_points: ${data.num_points}
up_axis: 2
temperature: 0.0           # reduce=mean does not use the clusters
