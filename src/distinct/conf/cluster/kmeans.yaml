# k-means (scikit-learn, k-means++ init) of the memory bank (callbacks/recluster.yaml runs it)
_target_: distinct.clustering.kmeans
_partial_: true
n_init: 10
