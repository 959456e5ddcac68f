# @package _global_
# Best and worst views of a scene by mean visible distinctiveness.
app:
  name: views
  run: distinct.apps.views.run

views:
  mesh: null               # scene mesh file (z up); null = the synthetic demo scene below
  synthetic:               # objects (family/class of distinct.data.synthetic, or mesh files)
    objects: [synthetic_mix/chair, synthetic_mix/table, synthetic_mix/lamp,
              airplanes/four_engine, synthetic_mix/mug, airplanes/tail_engine]
    spacing: 1.5           # m between object centres
    object_size: 0.8       # m, longest side of every object
    margin: 0.75           # m of floor around the objects
  patch_diameter: 1.0      # crop diameter in scene units (~1 m, the size of a trained object)
  patch_cover: 0.6         # every point within patch_cover * radius of a patch centre
  points_per_patch: 2048
  scene_normalize: true    # one min-max of the merged raw scores over the scene (false: per patch,
                           # which stretches bare-floor patches to the full range; docs/RESULTS.md)
  num_points: 40000        # dense scene samples that patches are cut from
  num_visibility_points: 20000
  num_cameras: 50          # uniform on the upper hemisphere
  fov_deg: 60
  target: null             # [xmin, ymin, zmin, xmax, ymax, zmax]: local best view of that box
  render: true             # best_view.png, worst_view.png
  ray_engine: auto         # auto (embree when embreex is installed, else numpy) | embree | numpy
                           # (exact ray-triangle tests on an image-space grid, bounded memory)
  memory_budget_mb: 256    # numpy engine: candidate (ray, triangle) pairs tested at a time
