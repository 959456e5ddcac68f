# @package _global_
# Distinctiveness-guided retrieval: h (mean refined feature where d > threshold) vs g vs D2.
app:
  name: retrieval
  run: distinct.apps.retrieval.run

retrieval:
  index: ???               # HDF5 file, folder of meshes or point files, or an index.npz of a run
  query: null              # an index shape name or a shape file; null = index (+ evaluate) only
  descriptor: h            # h | g | d2 (D2 shape distribution, the classical baseline)
  threshold: 0.5           # Delta_d: h averages the points with d > threshold
  normalize: true          # L2-normalise h (g is unit length; keeps the g fallback comparable)
  k: 5                     # results returned
  num_points: null         # points per shape given to the network (null = the checkpoint's)
  pool_size: 2048          # points sampled per mesh / single file
  max_shapes: null
  d2_bins: 64
  d2_pairs: 8192
  evaluate: true           # leave-one-out precision@k / mAP when the index has class labels
  eval_k: [1, 5, 10]
  render: true             # strip.png: query + top-k coloured by d
