# The paper's grasp-synthesis protocol at scale (issue #15 item 4; docs/results.md, "At scale"):
# single frame, no conditioning, Shadow; DexSimple trained on >= 100k seed grasps of >= 400
# training objects and evaluated on >= 100 held-out objects at the five scales, with the learning
# curve 10k / 30k / 100k. A GPU overlay (not run here; `snakemake -n` resolves it):
#   snakemake --cores 16 --resources gpu=1 --configfile config/synthesis-scale.yaml evaluate
# Merged over config/config.yaml (mappings merge, lists replace). The plan (where the asset stage
# runs, what each stage costs) is in docs/results.md.
device: cuda
workdir: data/work/synthesis-scale
kernel_cache: data/work/synthesis-scale/cache/warp
objects:
  sources:
    # train and test shapes of the same 13 families from disjoint seeds (a procedural source's
    # seeds derive from its name); each source forces its split (objects.test_fraction unused)
    - type: procedural
      name: train
      count: 520                # ~480 accepted (the sphere family rolls off the table: rejected)
      families: all
      split: train
    - type: procedural
      name: test
      count: 130                # ~120 accepted
      families: all
      split: test
  # objects.coacd stays the default: on procedural shapes CoACD is ~6 s per object and the
  # asset stage ~15 s per object on one core (docs/results.md, "At scale"); the cheap setting
  # halves CoACD but halves the parts of the concave shapes (mug, bowl: 16 -> 8)
hands:
  build: [shadow]
grasp:
  steps: 6000                 # DexGraspNet's schedule
  annealing: {stepsize_period: 50, annealing_period: 30}
  init: {distance_lower_m: 0.2, distance_upper_m: 0.3}
  scales: [0.06, 0.08, 0.10, 0.12, 0.15]
  poses_per_scale: 1
  # kept share at 6000 steps (default grasp.keep, H100, Shadow): 240 of 512 = 47%
  # (docs/benchmarks.md, "Grasp quality"); ~480 x 5 items x 128 starts = ~307k train starts,
  # ~144k kept expected (100k needs a kept share of >= 33%)
  grasps_per_item: 128
  shard_size: 64
  batch_size: 16384
  metrics:
    simulate: false           # no SAPIEN test of the ~180k kept seed grasps (evaluate.train_on kept needs none)
generate:
  model: {global_points: 1024}
  train: {batch_size: 1024, lr: 0.0001, weights: {kl: 0.0001}}
  post_opt: {batch_size: 65536}
evaluate:
  hands: [shadow]
  train_on: kept
  steps: 5000                 # Adam steps per model at batch 1024: 50 epochs of 100k poses (108.8 ms/step on an H100)
  samples_per_item: 4         # ~600 test items: ~2,400 grasps per row
  ablations: [no_sdf, no_dis]
  train_sizes: [10000, 30000, 100000]
release:
  name: dexdata-synthesis-scale  # never built by the evaluate target; named apart from the others
