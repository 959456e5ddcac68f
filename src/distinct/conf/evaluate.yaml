# distinct evaluation suite: python evaluate.py task=<downsample|gt|fne_fpe|clusters> [...]
defaults:
  - _self_
  - task: downsample
  - importance: null        # importance=<name>: evaluate only this provider (with its keys)

task_name: evaluate
seed: 0
device: cpu
classifier:
  ckpt: null                # reference classifier (downsample, critical, saliency):
                            # outputs/classifier/<run>/checkpoints/last.ckpt
paths:
  output_dir: ${hydra:runtime.output_dir}
  data_dir: ${oc.env:DISTINCT_DATA_DIR,../shared/data}  # datasets; relative to where you launch

hydra:
  run:
    dir: outputs/evaluate/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/evaluate/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
