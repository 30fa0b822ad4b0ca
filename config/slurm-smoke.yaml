# Smoke overlay over config/ci.yaml: the real SLURM run of tests/dag/test_slurm.py (docs/scaling.md),
#   snakemake --profile config/profiles/slurm --configfile config/ci.yaml config/slurm-smoke.yaml
# Every rule kind the release needs, each once (23 jobs through sbatch against ci.yaml's 39: a SLURM
# job costs two Snakemake starts, ~45 s here under load, whatever it computes): one procedural box
# at one scale, one articulated drawer, the inspire hand, no generation rounds (round 0: the seed
# dataset). The session's local build of it (tests/dag/conftest.py) serves the report test too.
workdir: data/work/slurm-smoke
kernel_cache: data/work/slurm-smoke/cache/warp
objects:
  sources:
    - type: procedural
      name: proc
      count: 1
      families: [box]
  scales: [0.08]
articulation:
  objects: {count: 1, families: [drawer]}
generate:
  rounds: 0
release:
  name: dexdata-slurm-smoke   # its own release: no clash with a ci or default run in the same checkout
