# distinct: unsupervised distinctive-region detection. `python train.py --help` lists groups.
defaults:
  - _self_
  - scoring: geometric_contrast  # d of the report (metrics.json, distinctiveness*.npz),
                           # stored in last.ckpt so predict.py, evaluate.py and the apps score
                           # the same; real-data configs override it (conf/scoring/)
  - backbone: pointcnn          # the paper's network (X-Conv encoder + interpolation decoder)
  - scheduler: staircase   # the authors' learning-rate decay (conf/scheduler/)
  - callbacks: default
  - first_clusters: occupancy  # init_bank=descriptor's first clusters (conf/first_clusters/)
  - data: airplanes        # after the groups a data config may override (data/meshes.yaml)
  - attention: cbam
  - pooling: mean          # F_r -> g: the paper's mean; max / gem (conf/pooling/)
  - loss: joint
  - cluster: spectral       # the bank's clustering method; callbacks/recluster.yaml runs it
  - trainer: default
  - logger: tensorboard
  - bn_schedule: null       # bn_schedule=code: the code's BatchNorm momentum 0.5 -> 0.01
  - preset: null           # a collection's settings in one word: preset=meshes (your folder),
                           # modelnet10, h5, shapenet_airplanes, synthetic_mix (conf/preset/)
  - experiment: null
  - hparams_search: null

task_name: train
seed: 0
num_clusters: 2            # C: the clusters of the memory bank (a preset sets its collection's)
ckpt_path: null            # resume: ckpt_path=outputs/train/<run>/checkpoints/last.ckpt
optimized_metric: gt_auroc # what train.py returns to a sweeper (hparams_search)

optim:                     # Adam lr 0.01, beta (L2 weight decay) 1e-5, as the authors' code
  _target_: torch.optim.Adam
  _partial_: true
  lr: 0.01
  weight_decay: 1.0e-5

report:
  contrast_reference_shapes: 64  # training pools the contrast compares with, balanced over clusters
  curvature_k: 16          # neighbours of the PCA surface-variation baseline
  quality_shapes: 32       # held-out shapes of metrics.json's d_seed_stability,
                           # d_rotation_stability, d_peak_fraction (0: off)

separate_passes: false     # true: one forward per cloud type (anchor, positive, negative), so
                           # BatchNorm statistics are per type, as the authors' code; false: one
                           # pass over their concat (shared statistics); quality and speed of
                           # both: docs/RESULTS.md, docs/performance.md
keep_freed_memory: true    # glibc malloc keeps freed activations (no mmap + page faults per
                           # step): faster CPU steps; distinct.runtime.keep_freed_memory

paths:
  output_dir: ${hydra:runtime.output_dir}
  data_dir: ${oc.env:DISTINCT_DATA_DIR,../shared/data}  # datasets; relative to where you launch

hydra:
  run:
    dir: outputs/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/${task_name}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
