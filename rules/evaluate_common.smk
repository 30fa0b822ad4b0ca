# Input and parameter functions of rules/evaluate.smk (included from there; kept out of
# rules/common.smk). `snakemake --lint` wants rules and functions in separate files.
from dexdata.evaluate.curve import model_name


def eval_variants():
    ablations = config["evaluate"]["ablations"]
    return ["full"] + [a for a in ("no_sdf", "no_dis") if a in ablations]


def eval_train_sizes():
    """evaluate.train_sizes (the learning curve's sizes), or None."""
    return config["evaluate"].get("train_sizes")


def eval_models():
    """The model names: the variants, or <variant>_n<size> per size on a learning curve."""
    sizes = eval_train_sizes() or [None]
    return [model_name(v, n) for n in sizes for v in eval_variants()]


def eval_learning_curve_outputs():
    """The learning curve's CSV and PNG (evaluate.train_sizes), else none."""
    if eval_train_sizes() is None:
        return []
    return [
        work(paths.EVAL_LEARNING_CURVE_CSV, hand="{hand}"),
        work(paths.EVAL_LEARNING_CURVE_PNG, hand="{hand}"),
    ]


def eval_learning_curve_cli():
    """The learning curve's option of the shell line (none without a curve: the line of before)."""
    if eval_train_sizes() is None:
        return {}
    return {"learning_curve": "{output.learning_curve}"}


def eval_hands():
    hands = list(config["evaluate"]["hands"])
    missing = [h for h in hands if h not in HANDS]
    if missing:
        raise ValueError(
            f"evaluate.hands: {missing} not in hands.build {HANDS} (their assets and seed grasps are not built)"
        )
    return hands


def eval_outputs(template):
    """One output per model (eval_models); {hand} stays a wildcard."""
    return [work(template, hand="{hand}", variant=v) for v in eval_models()]


def eval_figure(template, variant, caption):
    """One variant's output, marked for the report with the variant as a label."""
    path = work(template, hand="{hand}", variant=variant)
    labels = {"hand": "{hand}", "variant": variant}
    return report(
        path,
        caption=caption,
        category="Evaluation",
        subcategory="DexSimple variants",
        labels=labels,
    )


def eval_figures(template, caption):
    """eval_outputs(template), each marked for the report."""
    return [eval_figure(template, v, caption) for v in eval_models()]


def get_evaluate_synthesis_input(wildcards):
    h = wildcards.hand
    return {
        **hand_dirs(h),
        "seed": [work(paths.SEED_SHARD, hand=h, shard=s) for s in SHARDS],
        "index": work(paths.OBJECTS_INDEX),
        "objects": get_object_step_dirs("prepared", "points", "stable", "coacd"),
    }


def evaluate_config_slice():
    """What the evaluation reads of the config (dexdata.evaluate.config_slice)."""
    from dexdata.evaluate import config_slice

    return config_values(config_slice(config))


def job_eval_models_dir(wildcards):
    return job_path(work(paths.EVAL_MODELS_DIR, hand=wildcards.hand))


def get_evaluate_summaries(wildcards):
    return [work(paths.EVAL_RESULTS_JSON, hand=h) for h in eval_hands()]


def get_evaluate_targets(wildcards):
    return [work(paths.EVAL_RESULTS, hand=h) for h in eval_hands()] + [
        work(paths.EVAL_SUMMARY_CSV),
        work(paths.EVAL_SUMMARY_MD),
    ]
