# Large overlay for a GPU machine: `snakemake --cores 16 --configfile config/gpu.yaml`.
# Merged over config/config.yaml (mappings merge, lists replace).
device: cuda
workdir: data/work/gpu
kernel_cache: data/work/gpu/cache/warp
objects:
  sources:
    - type: procedural
      name: proc
      count: 1000
      families: all
  coacd:
    max_convex_hull: 24
    preprocess_resolution: 50
    mcts_iterations: 150
  stable_poses:
    max_poses: 6
hands:
  build: [shadow, inspire, ability, allegro, leap]
  spheres:
    surface_samples: 8192
