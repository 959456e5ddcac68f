# The mean over the network's refined channels, averaged over 8 views rotated about the up
# axis and over each point's 64 nearest neighbours. On folders whose types differ in known
# parts it marks them better than the cluster contrast (tails: AUROC 0.91-0.94 vs 0.69-0.80)
# or level with it; on ModelNet10 it is less seed-stable than the contrast (0.65 vs 0.79) and
# more than curvature (docs/RESULTS.md, "Your own collection").
rule: network
reduce: mean
passes: 8
smooth_k: 64
view_points: ${data.num_points}
up_axis: 2
temperature: 0.0           # reduce=mean does not use the clusters
