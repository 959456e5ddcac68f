# AUROC / average precision of importance vs known distinctive parts (synthetic sets).
name: gt
run: distinct.evaluation.tasks.run_gt
collection:                 # held-out synthetic airplanes, as train.py's report uses
  _target_: distinct.data.sources.load_synthetic
  family: airplanes
  num_shapes: 32
  pool_size: 2048
  seed: 100000
  frame: null               # shared | unit_sphere | null: the family's (as train.py)
providers: [curvature, rarity, random]
reference_collection:       # the training shapes, for providers that compare with a collection (rarity)
  _target_: distinct.data.sources.load_synthetic
  family: ${..collection.family}
  num_shapes: 64
  pool_size: 2048
  seed: 0
  frame: ${..collection.frame}
checkpoints: null           # {label: path} of distinct checkpoints
num_points: 1024          # random subset per shape (null: the whole pool)
num_shapes: null
seed: ${seed}
