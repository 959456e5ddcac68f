# @package callbacks.recluster
# aligned_parts, and while the first clusters are held the shapes they are unsure of (a
# negative silhouette in the descriptor: nearer, on average, to the other cluster) get no
# cluster target; each epoch they join the cluster whose centroid their g is nearest, so the
# network trained on the certain core places them rather than learning their first cluster.
defaults:
  - aligned_parts
  - _self_
core_silhouette: 0.0
