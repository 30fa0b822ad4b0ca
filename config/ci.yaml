# Tiny overlay for tests and CI: `snakemake --cores 2 --configfile config/ci.yaml`.
# Values here are merged over config/config.yaml (mappings merge, lists replace).
workdir: data/work/ci
kernel_cache: data/work/ci/cache/warp
objects:
  sources:
    - type: procedural
      name: proc
      count: 3
      families: [box, bottle, mug]
  scales: [0.08, 0.12]
  coacd:
    max_convex_hull: 8
    preprocess_resolution: 30
    resolution: 1000
    mcts_iterations: 40
    mcts_nodes: 10
    mcts_max_depth: 2
  point_cloud:
    num_points: 256
    oversample: 4
  stable_poses:
    max_poses: 2
hands:
  build: [inspire]
  spheres:
    surface_samples: 2048
grasp:
  scales: [0.08]
  shard_size: 2
  grasps_per_item: 2
  steps: 40
  annealing: {stepsize_period: 1, annealing_period: 1}
  init: {distance_lower_m: 0.03, distance_upper_m: 0.05}
articulation:
  objects: {count: 2, families: [drawer, door_cabinet]}
  grasps_per_object: 4
  steps: 40
  annealing: {stepsize_period: 1, annealing_period: 1}
trajectories:
  lift: {reach_iterations: 20}
generate:
  rounds: 1
  max_proposals: 24
  train: {steps: 300, batch_size: 16}
  post_opt: {steps: 30}
evaluate:
  hands: [inspire]
  steps: 20
  samples_per_item: 4
benchmark:                    # a few steps and one episode: the target runs, not the numbers
  tasks: [lift]
  hands: [inspire]
  splits: [train]
  episodes: 1
  network: {horizon: 8, num_points: 64, global_points: 64, pointnet_layers: [3, 16, 32, 64, 32],
            hidden_layers: [32, 32], latent_dim: 8}
  train: {steps: 3, batch_size: 8, log_every: 1, threads: 1}  # one thread: two trainings at once on 2 cores
  scaling: {policies: [dexsimple], fractions: [0.5, 1.0]}
release:
  name: dexdata-ci            # its own release: a ci run beside a default run publishes no clash
