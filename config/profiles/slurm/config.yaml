# Snakemake profile for a SLURM cluster: `snakemake --profile config/profiles/slurm`.
# Needs `pip install snakemake-executor-plugin-slurm` (not part of the default install; untested
# here, as this project's machines have no cluster). Jobs are per object and per hand, so the
# asset stage fans out to as many jobs as there are objects.
executor: slurm
jobs: 200
latency-wait: 60
rerun-incomplete: true
default-resources:
  mem_mb: 2000
  runtime: 30
  slurm_partition: "<your partition>"
