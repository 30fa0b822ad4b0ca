# Snakemake profile for one machine: `snakemake --profile config/profiles/local`.
# Jobs run as local processes, one per core; `--cores` defaults to every core of the machine.
# On a GPU node add `--configfile config/gpu.yaml` (device: cuda): the rules that run on the
# device then ask for `gpu=1`, and the cap below runs one of them at a time (each sizes its batch
# for the whole card) while CPU jobs (CoACD, SAPIEN) fill the other cores (docs/scaling.md).
cores: all
rerun-incomplete: true
printshellcmds: false
resources:
  gpu: 1
default-resources:
  mem_mb: 2000
