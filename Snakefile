# dexdata: the data engine's workflow. `snakemake --cores 2` builds everything the default
# config describes; `snakemake --cores 2 assets` builds the asset stage only.
import os

from snakemake.utils import min_version

from dexdata.config import check_config_files

min_version("8.20")

CONFIGFILE = os.path.join(workflow.basedir, "config", "config.yaml")
# Snakemake's own YAML reader keeps the last of two equal keys and does not say where a syntax
# error is: dexdata's reads the config file and the --configfile overlays first (file and line).
check_config_files([CONFIGFILE, *workflow.overwrite_configfiles])


configfile: CONFIGFILE


report: "report/workflow.rst"


include: "rules/common.smk"


wildcard_constraints:
    object_id="[A-Za-z0-9_.-]+",
    hand="[A-Za-z0-9_]+",
    shard="shard-[0-9]+",
    arti_id="art-[A-Za-z0-9_]+-[0-9]+",
    round="[1-9][0-9]*",


include: "rules/assets.smk"
include: "rules/seed.smk"
include: "rules/trajectories.smk"
include: "rules/articulation.smk"
include: "rules/simulate.smk"
include: "rules/generate.smk"
include: "rules/release.smk"
include: "rules/evaluate.smk"
include: "rules/benchmark.smk"


# a failed job's reason (from its log) in Snakemake's output, not only the log's path
onerror:
    report_failed_jobs(workflow)


rule all:
    default_target: True
    input:
        get_final_output(),
