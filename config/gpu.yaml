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
grasp:
  steps: 6000
  grasps_per_item: 64
  scales: [0.06, 0.08, 0.10, 0.12, 0.15]
  poses_per_scale: 2
  shard_size: 64
  batch_size: 16384
  annealing: {stepsize_period: 50, annealing_period: 30}
  init: {distance_lower_m: 0.2, distance_upper_m: 0.3}
hands:
  build: [shadow, inspire, ability, allegro, leap]
  spheres:
    surface_samples: 8192
generate:
  rounds: 3
  max_proposals: null
  shard_size: 64              # a round's proposals planned and simulated in shards, like the seed stage
  model: {global_points: 1024}
  train: {steps: 20000, batch_size: 1024, lr: 0.0001, weights: {kl: 0.0001}}
  post_opt: {batch_size: 65536}
release:
  name: dexdata-gpu           # its own release beside the default's and the ci's
