"""Path templates of everything the DAG writes, relative to the configured work folder.

The templates use ``{name}`` fields, which are both Python format fields and Snakemake
wildcards, so rules and library code share one definition (LeRobot-style).
"""

from __future__ import annotations

from pathlib import Path

# -- objects -----------------------------------------------------------------------------------
OBJECT_DIR = "assets/objects/{object_id}"
OBJECT_PREPARED_DIR = OBJECT_DIR + "/prepared"  # mesh.obj (unit radius), prepare.json
OBJECT_COACD_DIR = OBJECT_DIR + "/coacd"  # part_NNN.obj (unit radius), coacd.json
OBJECT_POINTS_DIR = OBJECT_DIR + "/points"  # points.npy (N, 6) xyz + normal, points.json
OBJECT_STABLE_DIR = OBJECT_DIR + "/stable"  # stable_poses.parquet, stable.json
OBJECTS_INDEX = "assets/objects.parquet"
OBJECT_REJECTS = "assets/rejects.parquet"
STABLE_POSES = "assets/stable_poses.parquet"

# -- hands -------------------------------------------------------------------------------------
HAND_DIR = "assets/hands/{hand}"
HAND_MODEL_DIR = HAND_DIR + "/model"  # sim.urdf, sim_floating.urdf, model.json
HAND_SPHERES_DIR = HAND_DIR + "/spheres"  # spheres.parquet, fit_report.parquet/.md, spheres.png
HAND_CONTACTS_DIR = HAND_DIR + "/contacts"  # contacts.parquet, contacts.json
HANDS_INDEX = "assets/hands.parquet"
HAND_REJECTS = "assets/hand_rejects.parquet"  # hands skipped by hands.on_invalid: skip

# -- seed grasps -------------------------------------------------------------------------------
SEED_SHARD = "seed/{hand}/{shard}.parquet"  # one hand, one shard of objects
SEED_SHARD_SUMMARY = "seed/{hand}/{shard}.json"
SEED_SUMMARY = "seed/summary.json"

# -- trajectories and simulation ---------------------------------------------------------------
TRAJ_SHARD = "trajectories/{hand}/{shard}.parquet"  # one demonstration per seed grasp
TRAJ_SHARD_SUMMARY = "trajectories/{hand}/{shard}.json"
SIM_SHARD = "simulate/{hand}/{shard}.parquet"  # the simulator's label of every trajectory
SIM_SHARD_SUMMARY = "simulate/{hand}/{shard}.json"
SIM_SUMMARY = "simulate/summary.json"
SIM_PREVIEW = "simulate/preview/{hand}.png"

# -- the articulation task ---------------------------------------------------------------------
ARTI_OBJECT_DIR = "assets/articulated/{arti_id}"  # mobility.urdf, meshes/, articulation.json
ARTI_SEED = "articulation/seed/{hand}.parquet"  # key poses on every articulated object
ARTI_SEED_SUMMARY = "articulation/seed/{hand}.json"
ARTI_TRAJ = "articulation/trajectories/{hand}.parquet"
ARTI_TRAJ_SUMMARY = "articulation/trajectories/{hand}.json"
ARTI_SIM = "articulation/simulate/{hand}.parquet"
ARTI_SIM_SUMMARY = "articulation/simulate/{hand}.json"


def shard_name(index: int) -> str:
    return f"shard-{index:04d}"


# -- file names inside step folders ------------------------------------------------------------
STATUS_JSON = {
    "prepared": "prepare.json",
    "coacd": "coacd.json",
    "points": "points.json",
    "stable": "stable.json",
}

LOG = "logs/{stage}/{rule}/{key}.log"
BENCHMARK = "benchmarks/{stage}/{rule}/{key}.tsv"


def work_path(workdir: str | Path, template: str, **fields: str) -> Path:
    """``workdir / template`` with the given fields filled in."""
    return Path(workdir) / template.format(**fields)

# -- generate (the iterative engine: docs/generate.md) --
GEN_ROUND_DIR = "generate/{hand}/round-{round}"
GEN_SEED_DATASET = "generate/{hand}/round-0/dataset.parquet"  # round 0: the seed lift successes
GEN_SEED_DATASET_SUMMARY = "generate/{hand}/round-0/dataset.json"
GEN_DATASET = GEN_ROUND_DIR + "/dataset.parquet"  # round r = round r-1 + new successes
GEN_DATASET_SUMMARY = GEN_ROUND_DIR + "/dataset.json"
GEN_MODEL = GEN_ROUND_DIR + "/dexsimple.pt"  # trained on round r-1
GEN_CURVES_CSV = GEN_ROUND_DIR + "/training_curves.csv"
GEN_CURVES_PNG = GEN_ROUND_DIR + "/training_curves.png"
GEN_PROPOSALS = GEN_ROUND_DIR + "/r{round}-proposals.parquet"  # post-optimised, kept key poses
GEN_PROPOSALS_SUMMARY = GEN_ROUND_DIR + "/r{round}-proposals.json"
# the round's proposals are planned and simulated per shard of objects (grasp.shard_size), like the seed stage
GEN_TRAJ = GEN_ROUND_DIR + "/r{round}-trajectories/{shard}.parquet"
GEN_TRAJ_SUMMARY = GEN_ROUND_DIR + "/r{round}-trajectories/{shard}.json"
GEN_SIM = GEN_ROUND_DIR + "/r{round}-simulate/{shard}.parquet"
GEN_SIM_SUMMARY = GEN_ROUND_DIR + "/r{round}-simulate/{shard}.json"
# articulation rounds (docs/generate.md "Articulation rounds"): a round's dataset is three tables
GEN_ARTI_ROUND_DIR = "generate/articulation/{hand}/round-{round}"
GEN_ARTI_SEED_KEYS = "generate/articulation/{hand}/round-0/keys.parquet"  # round 0: the seed successes
GEN_ARTI_SEED_TRAJ = "generate/articulation/{hand}/round-0/trajectories.parquet"
GEN_ARTI_SEED_SIM = "generate/articulation/{hand}/round-0/simulate.parquet"
GEN_ARTI_SEED_SUMMARY = "generate/articulation/{hand}/round-0/dataset.json"
GEN_ARTI_KEYS = GEN_ARTI_ROUND_DIR + "/keys.parquet"  # round r = round r-1 + new successes
GEN_ARTI_TRAJ = GEN_ARTI_ROUND_DIR + "/trajectories.parquet"
GEN_ARTI_SIM = GEN_ARTI_ROUND_DIR + "/simulate.parquet"
GEN_ARTI_SUMMARY = GEN_ARTI_ROUND_DIR + "/dataset.json"
GEN_ARTI_MODEL = GEN_ARTI_ROUND_DIR + "/dexsimple.pt"
GEN_ARTI_CURVES_CSV = GEN_ARTI_ROUND_DIR + "/training_curves.csv"
GEN_ARTI_CURVES_PNG = GEN_ARTI_ROUND_DIR + "/training_curves.png"
GEN_ARTI_PROPOSALS = GEN_ARTI_ROUND_DIR + "/r{round}-proposals.parquet"
GEN_ARTI_PROPOSALS_SUMMARY = GEN_ARTI_ROUND_DIR + "/r{round}-proposals.json"
GEN_ARTI_PROP_TRAJ = GEN_ARTI_ROUND_DIR + "/r{round}-trajectories.parquet"
GEN_ARTI_PROP_TRAJ_SUMMARY = GEN_ARTI_ROUND_DIR + "/r{round}-trajectories.json"
GEN_ARTI_PROP_SIM = GEN_ARTI_ROUND_DIR + "/r{round}-simulate.parquet"
GEN_ARTI_PROP_SIM_SUMMARY = GEN_ARTI_ROUND_DIR + "/r{round}-simulate.json"
GEN_SUMMARY = "generate/summary.json"
GEN_SUMMARY_CSV = "generate/summary.csv"
GEN_REPORT_DIR = "generate/report"  # <hand>/joint_histograms.png, coverage.*, entropy.*
RELEASE_RECEIPT = "release/{name}/{version}.json"  # where the release went and its content digest
RELEASE_REPORT = "release/{name}/{version}-report.html"  # copy of the published report.html
RELEASE_CONFIG = "release/{name}/{version}-config.json"  # the resolved config the manifest records

# -- evaluate --
# single-frame grasp synthesis on the test split (docs/results.md)
EVAL_DIR = "evaluate/{hand}"
EVAL_RESULTS = EVAL_DIR + "/results.parquet"  # one row per (variant, post_opt)
EVAL_RESULTS_JSON = EVAL_DIR + "/results.json"  # the rows, sizes, object lists, machine
EVAL_GRASPS = EVAL_DIR + "/grasps.parquet"  # every measured grasp (grasp schema + variant, post_opt, metrics)
EVAL_MODELS_DIR = EVAL_DIR + "/models"
EVAL_MODEL = EVAL_MODELS_DIR + "/{variant}.pt"  # DexSimple checkpoint of one model: <variant>, or <variant>_n<size> on a learning curve
EVAL_CURVES_CSV = EVAL_MODELS_DIR + "/{variant}_curves.csv"
EVAL_CURVES_PNG = EVAL_MODELS_DIR + "/{variant}_curves.png"
EVAL_LEARNING_CURVE_CSV = EVAL_DIR + "/learning_curve.csv"  # evaluate.train_sizes: one row per (variant, post_opt, size)
EVAL_LEARNING_CURVE_PNG = EVAL_DIR + "/learning_curve.png"  # SR any / all 6, pen, Q1 against the training-set size
EVAL_SUMMARY_CSV = "evaluate/results.csv"  # every hand's rows
EVAL_SUMMARY_MD = "evaluate/results.md"

# -- benchmark (policies trained on a release, evaluated closed-loop: docs/benchmark.md) --
BENCH_DIR = "benchmark/{task}/{hand}"
BENCH_OBS = BENCH_DIR + "/observations.parquet"  # the release's demonstrations as the env observes them
BENCH_RUN_DIR = BENCH_DIR + "/{policy}/data-{fraction}"  # one policy trained on a fraction of the train demos
BENCH_MODEL = BENCH_RUN_DIR + "/policy.pt"
BENCH_CURVES_CSV = BENCH_RUN_DIR + "/training_curves.csv"
BENCH_CURVES_PNG = BENCH_RUN_DIR + "/training_curves.png"
BENCH_EPISODES = BENCH_RUN_DIR + "/episodes.parquet"  # one row per closed-loop episode
BENCH_RESULTS = "benchmark/results.parquet"  # success rate per task, hand, policy, fraction, split
BENCH_RESULTS_MD = "benchmark/results.md"
BENCH_SCALING_PNG = "benchmark/scaling.png"  # success vs training demonstrations
