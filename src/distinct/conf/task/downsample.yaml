# Paper 4.2 / Table 1: keep n points by importance, classify with the reference classifier.
name: downsample
run: distinct.evaluation.tasks.run_downsample
classifier: ${classifier.ckpt}
collection:                 # the test clouds (full 2,048 points each)
  _target_: distinct.data.sources.load_h5
  path: ${paths.data_dir}/modelnet10/test.h5
  max_shapes: null
providers: [random, curvature, critical, saliency, fps]   # names in conf/importance/
reference_collection:       # training shapes for `rarity` (task.providers=[...,rarity])
  _target_: distinct.data.sources.load_h5
  path: ${paths.data_dir}/modelnet10/train.h5
  max_shapes: 200
checkpoints: null           # {label: path}: one `distinct` row per checkpoint (ablations)
sizes: [1024, 512, 256, 128, 64, 32]
seeds: [0, 1, 2]
rule: null                # null: each provider's own (fps: top); proportional | top
num_shapes: null          # random subset of the test shapes (null: all)
batch_size: 64
device: ${device}
