# Smoke overlay over config/ci.yaml: the real SLURM run of tests/dag/test_slurm.py (docs/scaling.md),
#   snakemake --profile config/profiles/slurm --configfile config/ci.yaml config/slurm-smoke.yaml
# Every rule kind the release needs, each once (23 jobs through sbatch against ci.yaml's 39: a SLURM
# job costs two Snakemake starts, whatever it computes): one procedural cylinder at one scale, one
# articulated drawer, the inspire hand, no generation rounds (round 0: the seed dataset). The
# session's local build of it (tests/dag/conftest.py) serves the report test too.
#
# Its release holds demonstrations of both tasks (the fixture fails, naming the seed and simulate
# counts, when it holds none; docs/decisions.md "The smoke release holds demonstrations"): with
# ci.yaml's seed settings (2 starts of 40 steps, annealing periods 1) the box this overlay had kept
# no grasp (E_fc 1.8 to 3.8, E_dis 0.07 to 0.19 m against the limits 1 and 0.04) and the drawer no
# key pose, so its release was empty. Here the seed schedule is the default config's (300 steps,
# periods 3 and 2, starts 5 to 10 cm off the hull), with 32 starts per item and 16 per articulated
# object: the optimisation is ~2 s of a seed job whose Snakemake and imports take the rest. Measured
# (2-core AMD EPYC, shared, 2026-12-18), 32 starts on one object each, seed kept / lifted: cylinder
# 6 / 4, bottle 3 / 2, convex hull 3 / 1, cone 1 / 0, capsule, sphere, mug, superquadric 0; the box
# of before 5 / 0 (all dropped). The cylinder is the one of the source named smoke0 (a procedural
# object's shape is seeded by its source name and index: `proc` gives another cylinder, 2 kept, 0
# lifted). The drawer: 3 of 16 key poses kept, 1 opened. This overlay's own build: 7 grasps kept,
# 4 lifted, 1 drawer opened: 5 demonstrations; 262 s fresh against 286 s for the box of before
# (same machine, back to back, load 4.3 to 4.9).
workdir: data/work/slurm-smoke
kernel_cache: data/work/slurm-smoke/cache/warp
objects:
  sources:
    - type: procedural
      name: smoke0              # its seed: derive_seed(seed, "procedural", "smoke0", 0)
      count: 1
      families: [cylinder]
  scales: [0.08]
grasp:                          # config.yaml's seed schedule (ci.yaml compresses it to 40 steps)
  grasps_per_item: 32
  steps: 300
  annealing: {stepsize_period: 3, annealing_period: 2}
  init: {distance_lower_m: 0.05, distance_upper_m: 0.10}
articulation:
  objects: {count: 1, families: [drawer]}
  grasps_per_object: 16
  steps: 300
  annealing: {stepsize_period: 3, annealing_period: 2}
generate:
  rounds: 0
release:
  name: dexdata-slurm-smoke   # its own release: no clash with a ci or default run in the same checkout
