# dexdata: the data engine's workflow. `snakemake --cores 2` builds everything the default
# config describes; `snakemake --cores 2 assets` builds the asset stage only.
import os

from snakemake.utils import min_version

min_version("8.20")


configfile: os.path.join(workflow.basedir, "config", "config.yaml")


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


rule all:
    default_target: True
    input:
        get_final_output(),
