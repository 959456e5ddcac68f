_target_: lightning.Trainer
default_root_dir: ${paths.output_dir}
max_epochs: 50            # presets set their collection's
accelerator: auto
devices: 1
log_every_n_steps: 1
num_sanity_val_steps: 0
limit_val_batches: 0
limit_train_batches: null
deterministic: false
enable_progress_bar: true
enable_model_summary: true
