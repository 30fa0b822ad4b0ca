# Snakemake profile for a SLURM cluster: `snakemake --profile config/profiles/slurm`.
# Needs snakemake-executor-plugin-slurm (environments/requirements.txt pins it). Assumes a shared
# file system: the repository, the work folder and the Python environment at the same paths on
# the submit host and every node. One job per object, per hand, per (hand, shard) and per
# (hand, round) (docs/scaling.md). Only dry-run here (tests/dag/test_profiles.py): no cluster.
executor: slurm
jobs: 200
latency-wait: 60
rerun-incomplete: true
# A job killed at its limit runs once more with twice the runtime and memory: the heavy rules declare
# both from their input and attempt (dexdata.resources, docs/scaling.md).
retries: 1
# The heavy rules carry mem_mb, runtime (minutes) and gpu (1 with device: cuda) themselves; these
# defaults are for the light ones (indexes, summaries: seconds, < 0.4 GB). No slurm_partition:
# jobs go to the cluster's default partition unless a site adds one, for all jobs here or per rule
# under set-resources (e.g. GPU rules to a GPU partition, see docs/scaling.md).
default-resources:
  mem_mb: 1000
  runtime: 10
