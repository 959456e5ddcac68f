# A folder of meshes (OFF/OBJ/PLY/STL/GLB), any depth: python train.py data=meshes data.root=...
defaults:
  # a user's folder: the read-out that marks the parts its types differ in best
  # (docs/RESULTS.md, "Your own collection"); modelnet10 keeps network_contrast
  - override /scoring@_global_.scoring: network_mean
  # a user's folder: the backbone that finds types differing in small parts, and a learning
  # rate that decays over the run so the clusters settle (docs/RESULTS.md, "Your own collection")
  - override /backbone@_global_.backbone: pointnet2_local
  - override /scheduler@_global_.scheduler: run_decay
  # the first clusters come from the random bank, as in the authors' code: training-free
  # descriptors of a folder split it by its proportions, and no null tells such a split
  # from types (docs/RESULTS.md, "Does a folder have types?")
  - _self_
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
max_epochs: 40             # trainer.max_epochs default for this data
batch_size: 16
num_workers: 0
num_classes: 40            # only used by loss=supervised
num_clusters: 8
up_axis: z                 # the files' up axis (x | y | z; ShapeNet: y): points are rotated
                           # to z up for training, and the model keeps it for predict.py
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
  cutout_prob: 0.0         # drop a ball of cutout_radius from the pool before sampling (0: off)
  cutout_radius: 0.25
