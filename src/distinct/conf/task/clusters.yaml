# NMI / ARI / Hungarian accuracy of a checkpoint's final clusters against class labels.
name: clusters
run: distinct.evaluation.tasks.run_clusters
collection:                 # the checkpoint's training set (same shapes, same order)
  _target_: distinct.data.sources.load_h5
  path: ${paths.data_dir}/modelnet10/train.h5
  max_shapes: null
eval_collection:            # optional held-out set, assigned to the nearest centroid
  _target_: distinct.data.sources.maybe_load_h5
  path: ${paths.data_dir}/modelnet10/test.h5
  max_shapes: null
ckpt: ???
device: ${device}
