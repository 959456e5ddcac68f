# ModelNet10 point clouds (PointNet HDF5 layout). Paths are relative to where you launch.
_target_: distinct.data.datamodule.ShapeDataModule
name: modelnet10
path: ${paths.data_dir}/modelnet10/train.h5
eval_path: ${paths.data_dir}/modelnet10/test.h5
max_shapes: null           # e.g. 500 for a quick run
num_points: 1024
batch_size: 16
num_workers: 0
num_classes: 10
up_axis: z                 # the files' up axis (x | y | z; ShapeNet: y): points are rotated
                           # to z up for training, and the model keeps it for predict.py
seed: ${seed}
train:
  _target_: distinct.data.sources.load_h5
  path: ${..path}
  max_shapes: ${..max_shapes}
  up_axis: ${..up_axis}
eval:
  _target_: distinct.data.sources.maybe_load_h5
  path: ${..eval_path}
  max_shapes: ${..max_shapes}
  up_axis: ${..up_axis}
augmentation:
  _target_: distinct.data.augment.Augmentation
  rotation: z              # ModelNet is upright: keep the up axis
  scale: [0.8, 1.2]
  shift: 0.2
  jitter_sigma: 0.005
  jitter_clip: 0.015
  perturb_sigma: 0.03
  perturb_clip: 0.09
