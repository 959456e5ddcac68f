# @package _global_
# Supervised reference PointNet (no T-Nets) for the evaluation suite (downsampling test,
# critical/saliency importance): python train.py experiment=classifier data=modelnet10
# Plain labelled clouds (no triplets), no re-clustering, no distinctiveness report.
defaults:
  - override /cluster: null
task_name: classifier
module:
  _target_: distinct.classifier.ClassifierModule
  _recursive_: false         # the module builds the net itself and stores its config
  net:
    _target_: distinct.models.classifier.PointNetClassifier
    num_classes: ${data.num_classes}
    point_mlp: [64, 64, 64, 128, 1024]
    head_mlp: [512, 256]
    dropout: 0.3
  optimizer: ${optim}
  scheduler: ${scheduler}
  label_smoothing: 0.0
optim:
  lr: 0.001
  weight_decay: 1.0e-4
scheduler:                   # x0.7 every ~3 ModelNet10 epochs
  decay_samples: 12000
data:
  _target_: distinct.data.labelled.LabelledDataModule
  num_points: 2048           # PointNet's training clouds; validation uses the full clouds
  batch_size: 32
  augmentation:
    rotation: z              # upright data (use so3 for arbitrarily oriented sets)
    scale: [0.8, 1.25]
    shift: 0.1
    jitter_sigma: 0.01
    jitter_clip: 0.05
    perturb_sigma: 0.0
trainer:
  max_epochs: 12
  limit_val_batches: 1.0
  check_val_every_n_epoch: 1
callbacks:                   # no bank, no distinctiveness to render
  recluster: null
  render:
    every_n_epochs: 0
    num_shapes: 0
optimized_metric: val/acc
