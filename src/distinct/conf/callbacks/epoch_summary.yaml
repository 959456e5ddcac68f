# One log line per epoch: losses, cluster metrics, time
epoch_summary:
  _target_: distinct.callbacks.EpochSummaryCallback
