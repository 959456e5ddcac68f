# Paper 4.4: FNE / FPE of a tested detector against a reference detector over r.
name: fne_fpe
run: distinct.evaluation.tasks.run_fne_fpe
detectors: [tested, reference]
tested: null                # checkpoint giving Q (e.g. the unsupervised one)
reference: null             # checkpoint giving Q^ (e.g. experiment=weak_sup)
collection:
  _target_: distinct.data.sources.load_h5
  path: ${paths.data_dir}/modelnet10/test.h5
  max_shapes: null
radii: [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1]
threshold: 0.2            # Q = {p : d > threshold} on min-max normalised d
num_points: null          # null: full clouds
num_shapes: 400           # random test shapes, as the paper
seed: ${seed}
