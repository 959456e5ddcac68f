# The learning rate in the logger (skipped when logger=null)
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch
