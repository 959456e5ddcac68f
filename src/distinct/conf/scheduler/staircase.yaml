# The authors' code: x0.7 every 200k training samples (staircase), floored at 1e-5
_target_: distinct.optim.staircase_exponential_decay
_partial_: true
samples_per_step: ${data.batch_size}
decay_samples: 200000
decay_rate: 0.7
min_lr: 1.0e-5
