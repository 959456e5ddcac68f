# distinct prediction: python predict.py ckpt=<run>/checkpoints/last.ckpt input=<file or folder>
ckpt: pretrained/modelnet10_pointcnn_c10.ckpt  # shipped ModelNet10 model (its card: .md
                           # beside it); or any train.py checkpoint (last.ckpt)
input: ???                 # a mesh / point-cloud / .h5 file, or a folder of them (recursive)
out: null                  # null: the Hydra run dir, outputs/predict/<date_time>
overwrite: false           # an out folder that already holds files (an earlier run's results)
                           # is refused; true: write over same-named files (others are kept)
task_name: predict
device: null               # null: cuda when available, else cpu
rule: null                 # geometric_contrast | network; null: the checkpoint's (train.py's
                           # scoring.rule when it stored its clustered clouds, else network)
reduce: null               # max | top3 | l2 | mean | contrast; null: the checkpoint's (max)
precision: fp32            # fp32 | bf16 (bfloat16 autocast: faster on GPUs and CPUs with
                           # native bf16 (AMX / AVX512-BF16), much slower without (warned);
                           # agreement with fp32: benchmarks/bench_precision.py)
progress: true             # progress bar over the input files

predict:
  num_points: null         # points per cloud fed to the network; null: the checkpoint's
  samplings: 1             # K: score K samplings and average d per vertex / input point
  passes: null             # rotated views per cloud; null: the checkpoint's (scoring.passes)
  smooth_k: null           # neighbours d is averaged over; null: the checkpoint's
  seed: 0                  # mesh sampling / cloud subset seed (pass k uses seed + k)
  batch_size: 32

projection:                # sampled points -> mesh vertices
  neighbors: 8             # average d of the k nearest samples of each vertex ...
  radius: null             # ... or of all samples within this radius (unit-sphere units)

export:
  outputs: [npz, txt, ply, png, html]  # html: <name>.html 3-D view + plotly.min.js once
  txt_value: d             # d (normalised) | raw (the authors' .txt files hold raw)
  up: null                 # the data's up axis for the PNG and 3-D views: null = the
                           # model's (its training data.up_axis; ModelNet: z) | z | y | x |
                           # auto (y when the shape looks y-up); drawn z-up, a shape that
                           # looks y-up is logged as a warning
  max_faces: 40000         # triangles drawn per PNG view (long ones split for display)
  view_faces: 6000         # triangles of a mesh's 3-D view (decimated for display)
  view_points: 6000        # points of a cloud's 3-D view (subsampled for display)

paths:
  output_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/${task_name}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
