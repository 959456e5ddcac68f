# distinct applications: `python apps.py app=<retrieval|sampling|views> checkpoint=<ckpt> ...`
defaults:
  - _self_
  - app: retrieval

checkpoint: null           # outputs/train/<run>/checkpoints/last.ckpt (required)
device: null               # null = cuda when available, else cpu
reduce: null               # channel reduction for d (max | top3 | l2 | mean | contrast); null: the checkpoint's
batch_size: 16             # clouds per network pass
seed: 0

paths:
  output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/apps/${app.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/apps/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
