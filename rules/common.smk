# Shared by all stage files: config validation, object enumeration, path, param and input helpers.
import importlib
import os
import sys

from snakemake.io import get_flag_value
from snakemake.utils import validate

from dexdata import paths
import dexdata.resources as job_costs
from dexdata.objects.sources import enumerate_sources
from dexdata.cli_util import ConfigValue, NotATrigger, config_values, failed_job_reasons
from dexdata.config import check_config, hand_rejects, write_resolved_config
from dexdata.physics.registry import engine_options, engines_of

# -- validate, then derive ----------------------------------------------------------------------
# dexdata's own check first: every problem at once, naming keys and files, and every hand of
# hands.build read and checked as its hand_model job would (an invalid hand stops the run here,
# before any job, unless hands.on_invalid is skip); then snakemake's validator, which also fills in
# the schema's defaults.
config.update(
    check_config(config, base_dir=workflow.basedir, source="snakemake config")
)


validate(config, "../config/schema.yaml")
# the config's mappings as params print as JSON on the shell lines (cli() below)
config.update({k: config_values(v) for k, v in config.items()})

WORK = config["workdir"]
# every entry the sources list: the objects, and the entries that are not (reject rows)
SOURCES = enumerate_sources(config["objects"], config["seed"], workflow.basedir)
OBJECTS = {o.object_id: o for o in SOURCES.objects}
# hands.on_invalid: skip: the hands that cannot be built are left out (their rows: the hand rejects
# table that index_hands writes)
HAND_REJECTS = (
    hand_rejects(config, workflow.basedir)
    if config["hands"]["on_invalid"] == "skip"
    else {}
)
for _hand, _reject in HAND_REJECTS.items():
    print(
        f"dexdata: hand {_hand!r} skipped (hands.on_invalid: skip): {_reject['reason']}",
        file=sys.stderr,
    )
HANDS = [h for h in config["hands"]["build"] if h not in HAND_REJECTS]


def report_failed_jobs(workflow):
    """The Snakefile's onerror handler: each failed job's reason, from its log (the failed jobs:
    Snakemake's scheduler's set; none where a Snakemake version lacks it)."""
    scheduler = getattr(workflow, "scheduler", None)
    for line in failed_job_reasons(getattr(scheduler, "failed", None) or ()):
        print(f"dexdata: failed job {line}", file=sys.stderr)


def work(template, **fields):
    """A path under the work folder; unfilled fields stay Snakemake wildcards."""
    return os.path.join(WORK, template.format(**fields) if fields else template)


def log_path(stage, step, key):
    return work(paths.LOG, stage=stage, rule=step, key=key)


def benchmark_path(stage, step, key):
    return work(paths.BENCHMARK, stage=stage, rule=step, key=key)


# -- how a rule calls a stage --------------------------------------------------------------------
# A rule's params name the config values its job reads, one param per value (a structured value such
# as an object spec or a hand entry as one param, with only the keys the job reads); its shell line
# is cli("<stage> <command>", out="{output}", ...): the command's declaration
# in dexdata/<stage>/__main__.py (COMMANDS) gives every option, `--name {params.name:q}` for the
# params, the rule's input, output, wildcards and threads for the others. tests/dag/test_cli.py
# checks that every rule's params are its command's param options, no more, no fewer.
def command_declaration(stage, command):
    """The declared options of `python -m dexdata.<stage> <command>`."""
    commands = importlib.import_module(f"dexdata.{stage}.__main__").COMMANDS
    return commands[command]


def cli(stage_command, **rule_options):
    """The shell line of `python -m dexdata.<stage> <command>`: the declared param options from
    {params}, the others as given (format strings of the rule's input, output, wildcards, threads),
    the job's output and errors into {log}."""
    from dexdata.cli_util import flag

    stage, command = stage_command.split()
    decl = command_declaration(stage, command)
    unknown = sorted(set(rule_options) - set(decl.rule_options()))
    missing = [
        n
        for n in decl.rule_options()
        if decl.options[n].required and n not in rule_options
    ]
    if unknown or missing:
        raise ValueError(
            f"{stage_command}: options {unknown} not declared as rule options, {missing} missing"
        )
    words = [f"python -m dexdata.{stage} {command}"]
    words += [f"{flag(n)} {{params.{n}:q}}" for n in decl.param_options()]
    words += [f"{flag(n)} {v}" for n, v in rule_options.items()]
    return " ".join(words) + " > {log} 2>&1"


# the warp kernel cache: a location, not an input; a param the params trigger does not record, so
# moving it reruns nothing (tests/dag/test_generate.py)
KERNEL_CACHE = NotATrigger(config["kernel_cache"])


def physics_engine_options(with_require=True):
    """The physics engines' options of a job (dexdata.physics.engine_options): simulate.mujoco for
    the MuJoCo engines among simulate.backend (and simulate.require when `with_require`); empty for
    a SAPIEN-only config, so simulate.mujoco reruns only jobs that simulate in MuJoCo.
    """
    sim = config["simulate"]
    engines = (
        engines_of(sim["backend"], sim["require"]) if with_require else [sim["backend"]]
    )
    return engine_options(engines, sim["mujoco"])


def gpus():
    """The `gpu` resource of the steps that run on the configured device: 1 on CUDA, else unset."""
    return 1 if config["device"].startswith("cuda") else None


def sim_gpus():
    """The `gpu` resource of the simulation jobs: 1 where one of their engines is MuJoCo Warp
    (a GPU engine) and the device is CUDA, else unset (SAPIEN and MuJoCo run on the CPU).
    """
    return (
        1 if config["device"].startswith("cuda") and "mjwarp" in SIM_ENGINES else None
    )


# -- what a heavy job declares: runtime and mem_mb from its input -------------------------------
# dexdata.resources holds the measured cost models; each modelled rule's units come from its input
# (read when the job is about to run) or from the config. A callable per resource, so Snakemake
# evaluates it per job and attempt (`--retries` reruns a killed job with more).
def _seed_starts(shard):
    g = config["grasp"]
    return (
        len(SHARDS[shard])
        * len(g["scales"])
        * g["poses_per_scale"]
        * g["grasps_per_item"]
    )


def _round_bound():
    """Most proposals a round plans: max_proposals, else pi x every seed start of a hand."""
    gen = config["generate"]
    if gen.get("max_proposals") is not None:
        return gen["max_proposals"]
    return gen["scaling_ratio"] * sum(_seed_starts(s) for s in SHARDS)


def _read_or(read, path, bound):
    """Units read from an input file. Not built yet: the FileNotFoundError (naming the input) makes
    Snakemake show the value as <TBD> and evaluate it again when the job is about to run. Without a
    shared file system (a default storage provider) the file may never be here: the config's
    upper bound instead."""
    if workflow.storage_settings.default_storage_provider is None:
        return read(path)
    try:
        return read(path)
    except FileNotFoundError:
        return bound


# every lift and articulation trajectory is rolled out once per engine (simulate.backend first, then
# simulate.require's others): the simulate jobs' cost grows with them
SIM_ENGINES = engines_of(config["simulate"]["backend"], config["simulate"]["require"])
MUJOCO_SUBSTEPS = config["simulate"]["mujoco"]["substeps"]


def _job_units(step, wildcards, input):
    """[(cost model name, units)] of one job of a modelled step."""
    objects = config["objects"]
    if step == "prepare_object":
        return [(step, job_costs.file_megabytes(input.sources))]
    if step == "decompose_object":
        faces = _read_or(
            job_costs.prepared_faces, input.prepared, objects["repair"]["max_faces"]
        )
        return [(step, faces)]
    if step == "check_object_poses":
        return [(step, len(objects["scales"]) * objects["stable_poses"]["max_poses"])]
    if step == "seed_grasps":
        g = config["grasp"]
        starts = _seed_starts(wildcards.shard)
        tests = starts if g["metrics"].get("simulate", True) else 0
        return [(step, starts * g["steps"]), ("grasp_tests", tests)]
    if step == "plan_trajectories":
        rows = _read_or(
            job_costs.parquet_rows, input.seed, _seed_starts(wildcards.shard)
        )
        return [(step, rows)]
    if step == "simulate_lift":
        rows = _read_or(
            job_costs.parquet_rows, input.trajectories, _seed_starts(wildcards.shard)
        )
        return [(step, job_costs.engine_rollouts(rows, SIM_ENGINES, MUJOCO_SUBSTEPS))]
    if step == "simulate_articulation":
        bound = len(ARTICULATED) * config["articulation"]["grasps_per_object"]
        rows = _read_or(job_costs.parquet_rows, input.trajectories, bound)
        return [
            (
                "simulate_lift",
                job_costs.engine_rollouts(rows, SIM_ENGINES, MUJOCO_SUBSTEPS),
            )
        ]
    if step == "plan_generated":
        rows = _read_or(job_costs.parquet_rows, input.proposals, _round_bound())
        return [("plan_trajectories", rows)]
    if step == "simulate_generated":
        rows = _read_or(job_costs.parquet_rows, input.trajectories, _round_bound())
        return [
            (
                "simulate_lift",
                job_costs.engine_rollouts(rows, SIM_ENGINES, MUJOCO_SUBSTEPS),
            )
        ]
    if step == "propose":
        gen = config["generate"]
        rows = _read_or(job_costs.parquet_rows, input.dataset, _round_bound())
        proposals = gen["scaling_ratio"] * rows
        if gen.get("max_proposals") is not None:
            proposals = min(proposals, gen["max_proposals"])
        return [(step, proposals)]
    if step == "train_dexsimple":
        return [(step, config["generate"]["train"]["steps"])]
    raise KeyError(f"no job units for step {step!r}")


def _declared(step, wildcards, input, attempt):
    terms = [
        (job_costs.cost_of(name, config["device"]), units)
        for name, units in _job_units(step, wildcards, input)
    ]
    return job_costs.declare(terms, attempt, **config["resources"])


def job_runtime(step):
    """The `runtime` (minutes) of a modelled step's jobs."""
    return lambda wildcards, input, attempt: _declared(step, wildcards, input, attempt)[
        0
    ]


def job_mem_mb(step):
    """The `mem_mb` of a modelled step's jobs."""
    return lambda wildcards, input, attempt: _declared(step, wildcards, input, attempt)[
        1
    ]


# -- paths as a job sees them -------------------------------------------------------------------
# Rules pass work-folder paths in `params` (a hand's folder, object folders, the work folder). On a
# shared file system a job reads them in place. Without one (the Kubernetes profile: every
# work-folder file goes through a default storage provider, docs/scaling.md) a job sees local
# copies of its declared inputs and outputs, so job_path() names the copy, the same path Snakemake
# puts in {input} and {output}. Files outside the work folder (object meshes, PartNet folders,
# hand descriptions) are local(): read in place, from the software environment or the sources.
def job_path(path):
    """A work-folder path as the job sees it: itself on a shared file system, else its copy."""
    if workflow.storage_settings.default_storage_provider is None:
        return path
    stored = workflow.modifier.path_modifier.modify(path)
    return str(get_flag_value(stored, "storage_object").local_path())


def job_paths(work_paths):
    """Work-folder paths as the job sees them."""
    return [job_path(p) for p in work_paths]


def job_hand_dir(wildcards):
    """The job's hand folder (assets/hands/<hand>)."""
    return job_path(work(paths.HAND_DIR, hand=wildcards.hand))


def job_workdir(wildcards):
    return job_path(WORK)


def job_shard_object_dirs(wildcards):
    """The object folders of the job's seed shard."""
    return job_paths(object_dir(o) for o in SHARDS[wildcards.shard])


def job_round_shard_object_dirs(wildcards):
    """The object folders of the job's round shard: the planner takes their proposals only."""
    return job_paths(object_dir(o) for o in ROUND_SHARDS[wildcards.shard])


def job_object_dirs(wildcards):
    """Every object folder."""
    return job_paths(all_object_dirs())


def job_articulated_dirs(wildcards):
    return job_paths(articulated_dirs())


# -- final targets ------------------------------------------------------------------------------
def get_assets_output():
    return [
        work(paths.OBJECTS_INDEX),
        work(paths.OBJECT_REJECTS),
        work(paths.STABLE_POSES),
        work(paths.HANDS_INDEX),
    ]


def get_final_output():
    return (
        get_assets_output()
        + [work(paths.SEED_SUMMARY), work(paths.SIM_SUMMARY)]
        + get_previews()
        + [work(paths.GEN_SUMMARY), release_receipt()]
    )


# -- objects ------------------------------------------------------------------------------------
def get_prepare_object_input(wildcards):
    return [local(f) for f in OBJECTS[wildcards.object_id].files]


def object_spec(wildcards):
    """The object's source spec (ObjectSpec.as_dict)."""
    return config_values(OBJECTS[wildcards.object_id].as_dict())


def get_index_objects_input(wildcards):
    return get_object_step_dirs("stable", "points", "prepared", "coacd")


def job_stable_dirs(wildcards):
    return job_paths(get_object_step_dirs("stable"))


def skipped_source_entries():
    """The sources' entries that are not objects (source path -> object id, reason): reject rows."""
    return config_values(
        {
            e.source: {"object_id": e.object_id, "reason": e.reason}
            for e in SOURCES.skipped
        }
    )


def forced_object_splits():
    """The split of every object whose source sets `split` (object id -> train | test); the
    others are split by objects.test_fraction."""
    return config_values(dict(SOURCES.forced_splits))


# -- hands --------------------------------------------------------------------------------------
# Keys of a hand entry that do not change its kinematic model (so editing them does not rerun it).
NON_MODEL_KEYS = ("spheres_per_link", "license")


def hand_entry(hand):
    return config["hands"]["registry"][hand]


def hand_model_entry(wildcards):
    """The hand's registry entry, but the keys that do not change its kinematic model."""
    entry = hand_entry(wildcards.hand)
    return ConfigValue({k: v for k, v in entry.items() if k not in NON_MODEL_KEYS})


def hand_spheres(wildcards):
    """hands.spheres, per_link from the hand's entry where it sets spheres_per_link."""
    cfg = ConfigValue(config["hands"]["spheres"])
    cfg["per_link"] = hand_entry(wildcards.hand).get(
        "spheres_per_link", cfg["per_link"]
    )
    return cfg


def get_index_hands_input(wildcards):
    return {
        "models": [work(paths.HAND_MODEL_DIR, hand=h) for h in HANDS],
        "spheres": [work(paths.HAND_SPHERES_DIR, hand=h) for h in HANDS],
        "contacts": [work(paths.HAND_CONTACTS_DIR, hand=h) for h in HANDS],
    }


def hand_rejects_rows():
    """hand -> {description, reason} of the hands skipped by hands.on_invalid: skip."""
    return config_values(HAND_REJECTS)


def hand_licenses():
    return ConfigValue({h: hand_entry(h)["license"] for h in HANDS})


def get_hand_description(wildcards):
    """The hand's URDF/MJCF, so that editing it reruns the hand. local(): it belongs to the
    software environment (package://) or the repository, never to a storage provider; the job
    resolves the entry again where it runs (docs/scaling.md)."""
    from dexdata.hands.registry import resolve_description

    entry = hand_entry(wildcards.hand)
    return local(str(resolve_description(entry["description"], workflow.basedir)))


# -- seed grasps --------------------------------------------------------------------------------
def shards(size):
    """Shard name -> object ids (in enumeration order, `size` objects each)."""
    ids = list(OBJECTS)
    return {
        paths.shard_name(i // size): ids[i : i + size] for i in range(0, len(ids), size)
    }


# the seed stage's shards (`grasp.shard_size`), and those of a round's planning and simulation
# jobs (`generate.shard_size`; null: all objects in one)
SHARDS = shards(int(config["grasp"]["shard_size"]))
ROUND_SHARDS = shards(config["generate"].get("shard_size") or max(1, len(OBJECTS)))


def object_dir(object_id):
    return work(paths.OBJECT_DIR, object_id=object_id)


def get_seed_grasps_input(wildcards):
    ids = SHARDS[wildcards.shard]
    return {
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "spheres": work(paths.HAND_SPHERES_DIR, hand=wildcards.hand),
        "contacts": work(paths.HAND_CONTACTS_DIR, hand=wildcards.hand),
        "prepared": [work(paths.OBJECT_PREPARED_DIR, object_id=o) for o in ids],
        "coacd": [work(paths.OBJECT_COACD_DIR, object_id=o) for o in ids],
        "points": [work(paths.OBJECT_POINTS_DIR, object_id=o) for o in ids],
        "stable": [work(paths.OBJECT_STABLE_DIR, object_id=o) for o in ids],
    }


def seed_grasp_block():
    """The grasp block as the seed stage reads it: all of it but shard_size (the grouping)."""
    return ConfigValue({k: v for k, v in config["grasp"].items() if k != "shard_size"})


def get_seed_output():
    return [work(paths.SEED_SHARD, hand=h, shard=s) for h in HANDS for s in SHARDS]


def get_seed_summaries():
    return [
        work(paths.SEED_SHARD_SUMMARY, hand=h, shard=s) for h in HANDS for s in SHARDS
    ]


# -- trajectories and simulation ----------------------------------------------------------------
def get_plan_trajectories_input(wildcards):
    return {
        **get_seed_grasps_input(wildcards),
        "seed": work(paths.SEED_SHARD, hand=wildcards.hand, shard=wildcards.shard),
    }


def get_trajectories_output():
    return [work(paths.TRAJ_SHARD, hand=h, shard=s) for h in HANDS for s in SHARDS]


def get_simulate_lift_input(wildcards):
    ids = SHARDS[wildcards.shard]
    return {
        "trajectories": work(
            paths.TRAJ_SHARD, hand=wildcards.hand, shard=wildcards.shard
        ),
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "coacd": [work(paths.OBJECT_COACD_DIR, object_id=o) for o in ids],
    }


def get_simulate_output():
    return [work(paths.SIM_SHARD, hand=h, shard=s) for h in HANDS for s in SHARDS]


def get_simulate_summaries():
    return [
        work(paths.SIM_SHARD_SUMMARY, hand=h, shard=s) for h in HANDS for s in SHARDS
    ]


def get_preview_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "trajectories": [
            work(paths.TRAJ_SHARD, hand=wildcards.hand, shard=s) for s in SHARDS
        ],
        "results": [
            work(paths.SIM_SHARD, hand=wildcards.hand, shard=s) for s in SHARDS
        ],
        "objects": get_object_step_dirs("prepared", "stable"),
    }


def get_previews():
    return [work(paths.SIM_PREVIEW, hand=h) for h in HANDS]


# -- the articulation task ------------------------------------------------------------------------
def articulated_objects():
    from dexdata.objects.articulated import articulated_specs

    cfg = config["articulation"]["objects"]
    families = None if cfg["families"] == "all" else list(cfg["families"])
    specs = articulated_specs(int(cfg["count"]), families, config["seed"])
    for i, src in enumerate(cfg.get("partnet", [])):
        name = "".join(
            c if c.isalnum() else "_" for c in os.path.basename(src["path"].rstrip("/"))
        )
        specs.append({"object_id": f"art-pn_{name}-{i:04d}", "partnet": src})
    return {s["object_id"]: s for s in specs}


ARTICULATED = articulated_objects()


def articulated_source(wildcards):
    """A PartNet-Mobility entry of articulation.objects.partnet, or {} (a procedural object)."""
    return ARTICULATED[wildcards.arti_id].get("partnet", {})


def articulated_family(wildcards):
    return ARTICULATED[wildcards.arti_id].get("family")


def articulated_partnet(wildcards):
    src = articulated_source(wildcards)
    return partnet_folder(src) if src else None


def articulated_joint(wildcards):
    return articulated_source(wildcards).get("joint") or None


def articulated_target_extent_m(wildcards):
    return articulated_source(wildcards).get("target_extent_m") or None


def articulated_seed(wildcards):
    """A procedural object's own seed; a PartNet folder's: the config's."""
    spec = ARTICULATED[wildcards.arti_id]
    return config["seed"] if "partnet" in spec else spec["seed"]


def partnet_folder(src):
    path = src["path"]
    return path if os.path.isabs(path) else os.path.join(workflow.basedir, path)


def get_make_articulated_input(wildcards):
    spec = ARTICULATED[wildcards.arti_id]
    if "partnet" not in spec:
        return []
    return [local(os.path.join(partnet_folder(spec["partnet"]), "mobility.urdf"))]


def articulated_dirs():
    return [work(paths.ARTI_OBJECT_DIR, arti_id=a) for a in ARTICULATED]


def get_seed_articulation_input(wildcards):
    return {
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "spheres": work(paths.HAND_SPHERES_DIR, hand=wildcards.hand),
        "contacts": work(paths.HAND_CONTACTS_DIR, hand=wildcards.hand),
        "objects": articulated_dirs(),
    }


def articulation_seed_block():
    """The articulation block as the key-pose search reads it: but objects (the make_articulated
    jobs) and opening (the trajectories)."""
    skip = ("objects", "opening")
    return ConfigValue(
        {k: v for k, v in config["articulation"].items() if k not in skip}
    )


def get_plan_articulation_input(wildcards):
    return {
        **get_seed_articulation_input(wildcards),
        "seed": work(paths.ARTI_SEED, hand=wildcards.hand),
    }


def get_articulation_trajectories():
    return [work(paths.ARTI_TRAJ, hand=h) for h in HANDS]


def get_simulate_articulation_input(wildcards):
    return {
        "trajectories": work(paths.ARTI_TRAJ, hand=wildcards.hand),
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "objects": articulated_dirs(),
    }


def get_articulation_results():
    return [work(paths.ARTI_SIM, hand=h) for h in HANDS]


def get_articulation_summaries():
    return [work(paths.ARTI_SIM_SUMMARY, hand=h) for h in HANDS]


# -- generate: the iterative engine -------------------------------------------------------------
ROUNDS = int(config.get("generate", {}).get("rounds", 0))


def all_object_dirs():
    return [object_dir(o) for o in OBJECTS]


def get_object_step_dirs(*steps):
    templates = {
        "prepared": paths.OBJECT_PREPARED_DIR,
        "points": paths.OBJECT_POINTS_DIR,
        "stable": paths.OBJECT_STABLE_DIR,
        "coacd": paths.OBJECT_COACD_DIR,
    }
    return [work(templates[s], object_id=o) for s in steps for o in OBJECTS]


def hand_dirs(hand):
    return {
        "model": work(paths.HAND_MODEL_DIR, hand=hand),
        "spheres": work(paths.HAND_SPHERES_DIR, hand=hand),
        "contacts": work(paths.HAND_CONTACTS_DIR, hand=hand),
    }


def previous_dataset(wildcards):
    return work(paths.GEN_DATASET, hand=wildcards.hand, round=int(wildcards.round) - 1)


def get_seed_dataset_input(wildcards):
    h = wildcards.hand
    return {
        **hand_dirs(h),
        "seed": [work(paths.SEED_SHARD, hand=h, shard=s) for s in SHARDS],
        "trajectories": [work(paths.TRAJ_SHARD, hand=h, shard=s) for s in SHARDS],
        "results": [work(paths.SIM_SHARD, hand=h, shard=s) for s in SHARDS],
        "points": get_object_step_dirs("points"),
    }


def get_train_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "dataset": previous_dataset(wildcards),
        "points": get_object_step_dirs("points"),
    }


def get_propose_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "checkpoint": work(paths.GEN_MODEL, hand=wildcards.hand, round=wildcards.round),
        "dataset": previous_dataset(wildcards),
        "objects": get_object_step_dirs("prepared", "points", "stable"),
    }


def get_plan_generated_input(wildcards):
    ids = ROUND_SHARDS[wildcards.shard]
    return {
        **hand_dirs(wildcards.hand),
        "proposals": work(
            paths.GEN_PROPOSALS, hand=wildcards.hand, round=wildcards.round
        ),
        "objects": [
            work(t, object_id=o)
            for o in ids
            for t in (paths.OBJECT_PREPARED_DIR, paths.OBJECT_STABLE_DIR)
        ],
    }


def get_simulate_generated_input(wildcards):
    return {
        "trajectories": work(
            paths.GEN_TRAJ,
            hand=wildcards.hand,
            round=wildcards.round,
            shard=wildcards.shard,
        ),
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "coacd": [
            work(paths.OBJECT_COACD_DIR, object_id=o)
            for o in ROUND_SHARDS[wildcards.shard]
        ],
    }


def get_merge_input(wildcards):
    h, r = wildcards.hand, wildcards.round
    return {
        **hand_dirs(h),
        "previous": previous_dataset(wildcards),
        "proposals": work(paths.GEN_PROPOSALS, hand=h, round=r),
        "trajectories": [
            work(paths.GEN_TRAJ, hand=h, round=r, shard=s) for s in ROUND_SHARDS
        ],
        "results": [
            work(paths.GEN_SIM, hand=h, round=r, shard=s) for s in ROUND_SHARDS
        ],
        "points": get_object_step_dirs("points"),
    }


def get_generate_datasets():
    return [
        work(paths.GEN_DATASET, hand=h, round=r)
        for h in HANDS
        for r in range(ROUNDS + 1)
    ]


def get_generate_summary_input(wildcards):
    return {
        "datasets": get_generate_datasets(),
        "round_summaries": [
            work(paths.GEN_DATASET_SUMMARY, hand=h, round=r)
            for h in HANDS
            for r in range(ROUNDS + 1)
        ],
        "proposal_summaries": [
            work(paths.GEN_PROPOSALS_SUMMARY, hand=h, round=r)
            for h in HANDS
            for r in range(1, ROUNDS + 1)
        ],
        "hands": [work(paths.HAND_SPHERES_DIR, hand=h) for h in HANDS],
        "models": [work(paths.HAND_MODEL_DIR, hand=h) for h in HANDS],
        "points": get_object_step_dirs("points"),
        "articulation_keys": get_articulation_rounds(),
        "articulation_round_summaries": [
            arti_round_summary(h, r) for h in HANDS for r in range(ROUNDS + 1)
        ],
        "articulation_proposal_summaries": [
            work(paths.GEN_ARTI_PROPOSALS_SUMMARY, hand=h, round=r)
            for h in HANDS
            for r in range(1, ROUNDS + 1)
        ],
    }


def job_hand_dirs(wildcards):
    return job_paths(work(paths.HAND_DIR, hand=h) for h in HANDS)


# -- generate: articulation rounds (docs/generate.md "Articulation rounds") ----------------------
def arti_round(hand, r):
    """The three tables of a hand's articulation round r (keys, trajectories, simulate)."""
    if int(r) == 0:
        return [
            work(p, hand=hand)
            for p in (
                paths.GEN_ARTI_SEED_KEYS,
                paths.GEN_ARTI_SEED_TRAJ,
                paths.GEN_ARTI_SEED_SIM,
            )
        ]
    return [
        work(p, hand=hand, round=r)
        for p in (paths.GEN_ARTI_KEYS, paths.GEN_ARTI_TRAJ, paths.GEN_ARTI_SIM)
    ]


def get_arti_seed_dataset_input(wildcards):
    h = wildcards.hand
    return {
        "model": work(paths.HAND_MODEL_DIR, hand=h),
        "seed": work(paths.ARTI_SEED, hand=h),
        "trajectories": work(paths.ARTI_TRAJ, hand=h),
        "results": work(paths.ARTI_SIM, hand=h),
        "objects": articulated_dirs(),
    }


def get_train_articulation_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "dataset": arti_round(wildcards.hand, int(wildcards.round) - 1)[0],
        "objects": articulated_dirs(),
    }


def get_propose_articulation_input(wildcards):
    h, r = wildcards.hand, wildcards.round
    return {
        **get_train_articulation_input(wildcards),
        "checkpoint": work(paths.GEN_ARTI_MODEL, hand=h, round=r),
    }


def get_plan_articulation_generated_input(wildcards):
    h, r = wildcards.hand, wildcards.round
    return {
        **hand_dirs(h),
        "proposals": work(paths.GEN_ARTI_PROPOSALS, hand=h, round=r),
        "objects": articulated_dirs(),
    }


def get_simulate_articulation_generated_input(wildcards):
    h, r = wildcards.hand, wildcards.round
    return {
        "trajectories": work(paths.GEN_ARTI_PROP_TRAJ, hand=h, round=r),
        "model": work(paths.HAND_MODEL_DIR, hand=h),
        "objects": articulated_dirs(),
    }


def get_merge_articulation_input(wildcards):
    h, r = wildcards.hand, wildcards.round
    return {
        "model": work(paths.HAND_MODEL_DIR, hand=h),
        "previous": arti_round(h, int(r) - 1),
        "proposals": work(paths.GEN_ARTI_PROPOSALS, hand=h, round=r),
        "trajectories": work(paths.GEN_ARTI_PROP_TRAJ, hand=h, round=r),
        "results": work(paths.GEN_ARTI_PROP_SIM, hand=h, round=r),
        "objects": articulated_dirs(),
    }


def arti_round_summary(hand, r):
    if int(r) == 0:
        return work(paths.GEN_ARTI_SEED_SUMMARY, hand=hand)
    return work(paths.GEN_ARTI_SUMMARY, hand=hand, round=r)


def get_articulation_rounds():
    """Every hand's articulation keys table of every round."""
    return [arti_round(h, r)[0] for h in HANDS for r in range(ROUNDS + 1)]


def articulation_post_block():
    """What the articulation proposals' E_post and keep read of the articulation block."""
    keys = ("weights", "keep", "num_targets", "torque_scale_m", "max_dist_m")
    return ConfigValue({k: v for k, v in config["articulation"].items() if k in keys})


def articulation_post_opt_block():
    """generate.post_opt with generate.articulation.post_opt's keys over it (whole values: its
    annealing replaces the lift's gentle one)."""
    gen = config["generate"]
    return ConfigValue({**gen["post_opt"], **gen["articulation"].get("post_opt", {})})


def articulation_train_block():
    """generate.train with generate.articulation.train over it (the articulation rounds' training)."""
    gen = config["generate"]
    return ConfigValue({**gen["train"], **gen["articulation"].get("train", {})})


# -- release -------------------------------------------------------------------------------------
def release_receipt():
    rel = config["release"]
    return work(paths.RELEASE_RECEIPT.format(name=rel["name"], version=rel["version"]))


def get_release_input(wildcards):
    return {
        "lift": [work(paths.GEN_DATASET, hand=h, round=ROUNDS) for h in HANDS],
        # the last articulation round of every hand (keys, trajectories, simulate)
        "articulation": [p for h in HANDS for p in arti_round(h, ROUNDS)],
        "index": work(paths.OBJECTS_INDEX),
        "summary": work(paths.GEN_SUMMARY),
        "config": work(paths.RELEASE_CONFIG.format(**config["release"])),
    }


def release_config():
    """The resolved config the release records, but kernel_cache (a cache location, passed apart
    as KERNEL_CACHE: moving the cache reruns nothing) and benchmark (it reads a release, it does
    not make one: a benchmark setting reruns no release)."""
    return ConfigValue(
        {k: v for k, v in config.items() if k not in ("kernel_cache", "benchmark")}
    )


def hand_licences():
    registry = config["hands"]["registry"]
    return ConfigValue({h: registry[h].get("license") or "" for h in HANDS})


def release_root():
    """The release root relative to the workflow's folder (the repository root, as the docs say),
    which is also the checkout whose git commit the manifest records."""
    root = config["release"]["root"]
    return root if os.path.isabs(root) else os.path.join(workflow.basedir, root)
