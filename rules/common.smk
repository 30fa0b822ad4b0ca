# Shared by all stage files: config validation, object enumeration, path and input helpers.
import json
import os
import shlex

from snakemake.io import get_flag_value
from snakemake.utils import validate

from dexdata import paths
from dexdata.objects.sources import enumerate_objects
from dexdata.config import check_config

# -- validate, then derive ----------------------------------------------------------------------
# dexdata's own check first: every problem at once, naming keys and files; then snakemake's
# validator, which also fills in the schema's defaults.
config.update(
    check_config(config, base_dir=workflow.basedir, source="snakemake config")
)


validate(config, "../config/schema.yaml")

WORK = config["workdir"]
OBJECTS = {
    o.object_id: o
    for o in enumerate_objects(config["objects"], config["seed"], workflow.basedir)
}
HANDS = list(config["hands"]["build"])


def work(template, **fields):
    """A path under the work folder; unfilled fields stay Snakemake wildcards."""
    return os.path.join(WORK, template.format(**fields) if fields else template)


def log_path(stage, step, key):
    return work(paths.LOG, stage=stage, rule=step, key=key)


def benchmark_path(stage, step, key):
    return work(paths.BENCHMARK, stage=stage, rule=step, key=key)


def as_arg(value):
    """A config value as one shell-quoted JSON argument."""
    return shlex.quote(json.dumps(value, sort_keys=True))


def gpus():
    """The `gpu` resource of the steps that run on the configured device: 1 on CUDA, else unset."""
    return 1 if config["device"].startswith("cuda") else None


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


def job_paths_arg(work_paths):
    """Work-folder paths as shell arguments, as the job sees them."""
    return " ".join(shlex.quote(job_path(p)) for p in work_paths)


def hand_dir_arg(hand):
    return shlex.quote(job_path(work(paths.HAND_DIR, hand=hand)))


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


def get_prepare_object_args(wildcards):
    spec = OBJECTS[wildcards.object_id].as_dict()
    return f"--spec {as_arg(spec)} --repair {as_arg(config['objects']['repair'])}"


def get_index_objects_input(wildcards):
    return get_object_step_dirs("stable", "points", "prepared", "coacd")


def get_index_objects_stable_dirs(wildcards):
    return job_paths_arg(get_object_step_dirs("stable"))


# -- hands --------------------------------------------------------------------------------------
# Keys of a hand entry that do not change its kinematic model (so editing them does not rerun it).
NON_MODEL_KEYS = ("spheres_per_link", "license")


def hand_entry(hand):
    return config["hands"]["registry"][hand]


def get_hand_model_args(wildcards):
    entry = {
        k: v for k, v in hand_entry(wildcards.hand).items() if k not in NON_MODEL_KEYS
    }
    return f"--name {wildcards.hand} --entry {as_arg(entry)} --base-dir {shlex.quote(str(workflow.basedir))}"


def get_hand_spheres_args(wildcards):
    cfg = dict(config["hands"]["spheres"])
    cfg["per_link"] = hand_entry(wildcards.hand).get(
        "spheres_per_link", cfg["per_link"]
    )
    cache = shlex.quote(config["kernel_cache"])
    return f"--spheres {as_arg(cfg)} --seed {config['seed']} --kernel-cache {cache}"


def get_hand_contacts_args(wildcards):
    return f"--contacts {as_arg(config['hands']['contacts'])} --seed {config['seed']}"


def get_index_hands_input(wildcards):
    return {
        "models": [work(paths.HAND_MODEL_DIR, hand=h) for h in HANDS],
        "spheres": [work(paths.HAND_SPHERES_DIR, hand=h) for h in HANDS],
        "contacts": [work(paths.HAND_CONTACTS_DIR, hand=h) for h in HANDS],
    }


def get_index_hands_args(wildcards):
    licenses = {h: hand_entry(h)["license"] for h in HANDS}
    return f"--hands {' '.join(HANDS)} --licenses {as_arg(licenses)}"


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


def get_seed_grasps_args(wildcards):
    dirs = job_paths_arg(object_dir(o) for o in SHARDS[wildcards.shard])
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --grasp {as_arg(config['grasp'])} --seed {config['seed']} --device {config['device']}"
        f" --kernel-cache {shlex.quote(config['kernel_cache'])} --workdir {shlex.quote(job_path(WORK))}"
        f" --sim {as_arg(config['objects']['sim'])}"
    )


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


def get_plan_trajectories_args(wildcards):
    dirs = job_paths_arg(object_dir(o) for o in SHARDS[wildcards.shard])
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --grasp {as_arg(config['grasp'])} --trajectories {as_arg(config['trajectories'])}"
        f" --seed {config['seed']} --device {config['device']}"
        f" --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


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


def get_simulate_lift_args(wildcards):
    dirs = job_paths_arg(object_dir(o) for o in SHARDS[wildcards.shard])
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --simulate {as_arg(config['simulate'])} --sim {as_arg(config['objects']['sim'])}"
    )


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


def get_preview_args(wildcards):
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {all_object_dirs_arg()}"
        f" --grasp {as_arg(config['grasp'])}"
        f" --reach-frames {config['trajectories']['lift']['reach_frames']}"
        f" --count {config['simulate']['preview_count']}"
        f" --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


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


def get_make_articulated_args(wildcards):
    spec = ARTICULATED[wildcards.arti_id]
    if "partnet" not in spec:
        return f"--family {spec['family']} --seed {spec['seed']}"
    src = spec["partnet"]
    args = f"--partnet {shlex.quote(partnet_folder(src))} --seed {config['seed']}"
    if src.get("joint"):
        args += f" --joint {shlex.quote(src['joint'])}"
    if src.get("target_extent_m"):
        args += f" --target-extent-m {src['target_extent_m']}"
    return args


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


def get_seed_articulation_args(wildcards):
    dirs = job_paths_arg(articulated_dirs())
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --articulation {as_arg(config['articulation'])} --seed {config['seed']}"
        f" --device {config['device']} --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


def get_plan_articulation_input(wildcards):
    return {
        **get_seed_articulation_input(wildcards),
        "seed": work(paths.ARTI_SEED, hand=wildcards.hand),
    }


def get_plan_articulation_args(wildcards):
    dirs = job_paths_arg(articulated_dirs())
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --trajectories {as_arg(config['trajectories'])}"
        f" --articulation {as_arg(config['articulation'])} --seed {config['seed']}"
        f" --device {config['device']} --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


def get_articulation_trajectories():
    return [work(paths.ARTI_TRAJ, hand=h) for h in HANDS]


def get_simulate_articulation_input(wildcards):
    return {
        "trajectories": work(paths.ARTI_TRAJ, hand=wildcards.hand),
        "model": work(paths.HAND_MODEL_DIR, hand=wildcards.hand),
        "objects": articulated_dirs(),
    }


def get_simulate_articulation_args(wildcards):
    dirs = job_paths_arg(articulated_dirs())
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)} --object-dirs {dirs}"
        f" --simulate {as_arg(config['simulate'])} --sim {as_arg(config['objects']['sim'])}"
    )


def get_articulation_results():
    return [work(paths.ARTI_SIM, hand=h) for h in HANDS]


def get_articulation_summaries():
    return [work(paths.ARTI_SIM_SUMMARY, hand=h) for h in HANDS]


# -- generate: the iterative engine -------------------------------------------------------------
ROUNDS = int(config.get("generate", {}).get("rounds", 0))


def generate_block():
    """The generate block without `rounds` (raising R must not rerun rounds 1..R-1) and
    `shard_size` (regrouping the planning jobs reruns those, not the proposals)."""
    return {
        k: v for k, v in config["generate"].items() if k not in ("rounds", "shard_size")
    }


def all_object_dirs():
    return [object_dir(o) for o in OBJECTS]


def all_object_dirs_arg():
    return job_paths_arg(all_object_dirs())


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


def get_seed_dataset_hand_dir(wildcards):
    return hand_dir_arg(wildcards.hand)


def get_seed_dataset_object_dirs(wildcards):
    return all_object_dirs_arg()


def get_train_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "dataset": previous_dataset(wildcards),
        "points": get_object_step_dirs("points"),
    }


def get_train_args(wildcards):
    g = config["generate"]
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)}"
        f" --object-dirs {all_object_dirs_arg()} --model {as_arg(g['model'])}"
        f" --train {as_arg(g['train'])} --seed {config['seed']} --round {wildcards.round}"
        f" --device {config['device']} --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


def get_propose_input(wildcards):
    return {
        **hand_dirs(wildcards.hand),
        "checkpoint": work(paths.GEN_MODEL, hand=wildcards.hand, round=wildcards.round),
        "dataset": previous_dataset(wildcards),
        "objects": get_object_step_dirs("prepared", "points", "stable"),
    }


def get_propose_args(wildcards):
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)}"
        f" --object-dirs {all_object_dirs_arg()} --grasp {as_arg(config['grasp'])}"
        f" --generate {as_arg(generate_block())} --seed {config['seed']} --round {wildcards.round}"
        f" --device {config['device']} --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


def round_shard_dirs_arg(shard):
    return job_paths_arg(object_dir(o) for o in ROUND_SHARDS[shard])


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


def get_plan_generated_args(wildcards):
    """One shard's objects: the planner takes the proposals of those objects only."""
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)}"
        f" --object-dirs {round_shard_dirs_arg(wildcards.shard)} --only-given-objects"
        f" --grasp {as_arg(config['grasp'])}"
        f" --trajectories {as_arg(config['trajectories'])} --seed {config['seed']}"
        f" --device {config['device']} --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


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


def get_simulate_generated_args(wildcards):
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)}"
        f" --object-dirs {round_shard_dirs_arg(wildcards.shard)}"
        f" --simulate {as_arg(config['simulate'])} --sim {as_arg(config['objects']['sim'])}"
    )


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


def get_merge_args(wildcards):
    return (
        f"--hand-dir {hand_dir_arg(wildcards.hand)}"
        f" --object-dirs {all_object_dirs_arg()} --generate {as_arg(generate_block())}"
        f" --seed {config['seed']} --round {wildcards.round}"
    )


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
    }


def get_generate_summary_args(wildcards):
    hands = job_paths_arg(work(paths.HAND_DIR, hand=h) for h in HANDS)
    return (
        f"--hand-dirs {hands} --object-dirs {all_object_dirs_arg()}"
        f" --kernel-cache {shlex.quote(config['kernel_cache'])}"
    )


# -- release -------------------------------------------------------------------------------------
def release_receipt():
    rel = config["release"]
    return work(paths.RELEASE_RECEIPT.format(name=rel["name"], version=rel["version"]))


def get_release_input(wildcards):
    return {
        "lift": [work(paths.GEN_DATASET, hand=h, round=ROUNDS) for h in HANDS],
        "articulation": [
            work(p, hand=h)
            for h in HANDS
            for p in (paths.ARTI_SEED, paths.ARTI_TRAJ, paths.ARTI_SIM)
        ],
        "index": work(paths.OBJECTS_INDEX),
        "summary": work(paths.GEN_SUMMARY),
    }


def get_release_args(wildcards):
    """The release root relative to the workflow's folder (the repository root, as the docs say),
    which is also the checkout whose git commit the manifest records."""
    licences = {h: config["hands"]["registry"][h].get("license") or "" for h in HANDS}
    root = config["release"]["root"]
    root = root if os.path.isabs(root) else os.path.join(workflow.basedir, root)
    return (
        f"--workdir {shlex.quote(job_path(WORK))} --config {as_arg(config)} --licences {as_arg(licences)}"
        f" --root {shlex.quote(root)} --repo {shlex.quote(str(workflow.basedir))}"
    )
