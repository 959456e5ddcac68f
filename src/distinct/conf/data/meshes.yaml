# A folder of meshes (OFF/OBJ/PLY/STL/GLB), any depth: python train.py preset=meshes data.root=...
_target_: distinct.data.datamodule.ShapeDataModule
name: meshes
root: ???
split: null                # keep only files under a folder of this name (e.g. train)
eval_root: null            # optional held-out folder
eval_split: null
pool_size: 2048
cache_dir: ~/.cache/distinct/meshes   # samples keyed by file content: a rerun does not resample
strict: false              # true: a broken mesh is an error instead of a skipped file
max_shapes: null
num_points: 1024
batch_size: 16
num_workers: 0
num_classes: 40            # only used by loss=supervised
up_axis: z                 # the files' up axis (x | y | z; ShapeNet: y): points are rotated
                           # to z up for training, and the model keeps it for predict.py
scale_axes: false          # true: every shape scaled per axis to its extent (proportions
                           # factored out; docs/RESULTS.md, "Does a folder have types?")
seed: ${seed}
train:
  _target_: distinct.data.sources.load_mesh_folder
  root: ${..root}
  pool_size: ${..pool_size}
  split: ${..split}
  cache_dir: ${..cache_dir}
  strict: ${..strict}
  max_shapes: ${..max_shapes}
  up_axis: ${..up_axis}
eval:
  _target_: distinct.data.sources.maybe_load_mesh_folder
  root: ${..eval_root}
  pool_size: ${..pool_size}
  split: ${..eval_split}
  cache_dir: ${..cache_dir}
  strict: ${..strict}
  up_axis: ${..up_axis}
augmentation:
  _target_: distinct.data.augment.Augmentation
  rotation: z              # files in a shared upright frame (z up); so3 for arbitrarily
                           # oriented collections (then also callbacks.recluster.init_bank=random)
  scale: [0.8, 1.2]
  shift: 0.2
  jitter_sigma: 0.005
  jitter_clip: 0.015
  perturb_sigma: 0.03
  perturb_clip: 0.09
