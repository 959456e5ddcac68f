# The authors' BatchNorm schedule: TF decay 0.5 -> 0.99 (PyTorch momentum 0.5 -> 0.01),
# halving (1 - decay) every 200k samples.
_target_: distinct.callbacks.BatchNormMomentumScheduler
samples_per_step: ${data.batch_size}
initial_decay: 0.5
final_decay: 0.99
decay_rate: 0.5
decay_samples: 200000
