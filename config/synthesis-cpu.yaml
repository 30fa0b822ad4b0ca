# The grasp-synthesis learning curve sized for one CPU core (docs/results.md, "Learning curve on
# this CPU"): `OMP_NUM_THREADS=1 snakemake --cores 1 --configfile config/synthesis-cpu.yaml evaluate`.
# Shadow only; train and test objects from two procedural sources (disjoint seeds: a source's
# seeds derive from its name), each source's split forced; seed stage at the CPU schedule
# (300 steps; it kept 3-6% of the starts here), all five scales.
# Merged over config/config.yaml (mappings merge, lists replace).
workdir: data/work/synthesis-cpu
kernel_cache: data/work/synthesis-cpu/cache/warp
objects:
  sources:
    - type: procedural
      name: train
      count: 72                 # about 5-6 of each of the 13 families
      families: all
      split: train
    - type: procedural
      name: test
      count: 12                 # held-out shapes of the same families, other seeds
      families: all
      split: test
hands:
  build: [shadow]
grasp:
  scales: [0.06, 0.08, 0.10, 0.12, 0.15]  # the protocol's five scales
  poses_per_scale: 1
  grasps_per_item: 32         # starts per (object, scale, pose): 84 objects x 5 scales x 32
  shard_size: 8
evaluate:
  hands: [shadow]
  steps: 300                  # Adam steps per model, the same at every training-set size
  samples_per_item: 4         # grasps per test (object, scale, pose)
  ablations: [no_sdf, no_dis]
  train_sizes: [40, 125, 400] # nested random subsets of the kept train grasps (10x; ~5% of ~10k train starts kept)
release:
  name: dexdata-synthesis-cpu # never built by the evaluate target; named apart from the default's
