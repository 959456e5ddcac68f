# last.ckpt at the end of every every_n_epochs-th epoch (a killed run resumes from it)
checkpoint:
  _target_: distinct.callbacks.run_checkpoint
  dirpath: ${paths.output_dir}/checkpoints
  every_n_epochs: 1
  keep_all: false          # true: also keep checkpoints/epoch<NNN>.ckpt (learning curves)
