# Embedded default: synthetic four-engine vs tail-engine airplanes (the paper's intra-class
# experiment). Ground-truth distinctive parts are known exactly; see distinct.data.synthetic.
_target_: distinct.data.datamodule.ShapeDataModule
name: ${.family}
family: airplanes
num_shapes: 64             # training shapes (split equally over the family's types)
num_eval_shapes: 32        # held-out shapes (another generator seed) for gt_auroc
pool_size: 2048            # points pre-sampled per shape; clouds are subsets
frame: null                # shared | unit_sphere | null (the family's: shared, mix: unit_sphere)
num_points: 1024
batch_size: 16
num_workers: 0
num_classes: 2
seed: ${seed}
train:
  _target_: distinct.data.sources.load_synthetic
  family: ${..family}
  num_shapes: ${..num_shapes}
  pool_size: ${..pool_size}
  seed: ${..seed}
  frame: ${..frame}
eval:
  _target_: distinct.data.sources.load_synthetic
  family: ${..family}
  num_shapes: ${..num_eval_shapes}
  pool_size: ${..pool_size}
  seed: 100000             # disjoint from any training seed
  frame: ${..frame}
augmentation:
  _target_: distinct.data.augment.Augmentation
  rotation: z              # so3 | z | none
  scale: [0.8, 1.2]
  shift: 0.2
  jitter_sigma: 0.005
  jitter_clip: 0.015
  perturb_sigma: 0.03
  perturb_clip: 0.09
