# Ward agglomerative clustering of the memory bank (callbacks/recluster.yaml runs it)
_target_: distinct.clustering.agglomerative
_partial_: true
