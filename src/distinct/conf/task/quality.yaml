# Label-free quality of d (seed / rotation stability, peak fraction), plus the gt AUROC
# where the collection has part masks and Table-1 accuracy when classifier.ckpt is set.
name: quality
run: distinct.evaluation.tasks.run_quality
classifier: ${classifier.ckpt}
classifier_optional: true    # without one, no Table-1 columns
collection:                 # the test clouds (2,048 points: two halves of 1,024)
  _target_: distinct.data.sources.load_h5
  path: ${paths.data_dir}/modelnet10/test.h5
  max_shapes: null
providers: [curvature, random]   # names in conf/importance/
checkpoints: null           # {label: path or {ckpt: path, passes: 8, ...}}: distinct rows
num_shapes: 100             # random subset of the shapes (null: all)
up_axis: 2                  # rotation stability: random rotations about this axis (ModelNet: z)
sizes: [512, 256, 128, 64, 32]   # Table-1 n (with a classifier)
seeds: [0, 1, 2]
seed: ${seed}
batch_size: 64
device: ${device}
