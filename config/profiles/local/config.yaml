# Snakemake profile for one machine: `snakemake --profile config/profiles/local`.
# Jobs run as local processes, one per core; `--cores` defaults to every core of the machine.
cores: all
rerun-incomplete: true
printshellcmds: false
default-resources:
  mem_mb: 2000
