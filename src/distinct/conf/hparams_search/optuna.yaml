# @package _global_
# Optuna over alpha and beta: python train.py hparams_search=optuna
# (needs the optional extra: pip install -e ".[optuna]")
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: gt_auroc
hydra:
  mode: MULTIRUN
  sweeper:
    storage: null
    study_name: distinct_alpha_beta
    n_jobs: 1
    direction: maximize
    n_trials: 12
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
    params:
      loss.alpha: tag(log, interval(0.1, 10.0))
      optim.weight_decay: tag(log, interval(1.0e-6, 1.0e-4))
