# The evaluation stage: single-frame grasp synthesis on the test split (docs/results.md).
# DexSimple trained on the train split's seed grasps per hand and variant (full + ablations),
# sampled on the test objects, measured as sampled and after E_post; with evaluate.train_sizes,
# once per size on nested subsets (the learning curve). Target `evaluate` (not part of `all`).


include: "evaluate_common.smk"


rule evaluate_synthesis:
    input:
        unpack(get_evaluate_synthesis_input),
    output:
        results=work(paths.EVAL_RESULTS),
        summary=work(paths.EVAL_RESULTS_JSON),
        grasps=work(paths.EVAL_GRASPS),
        models=eval_outputs(paths.EVAL_MODEL),
        curves_csv=eval_outputs(paths.EVAL_CURVES_CSV),
        curves_png=eval_figures(paths.EVAL_CURVES_PNG, "../report/evaluate_curves.rst"),
        learning_curve=eval_learning_curve_outputs(),
    log:
        log_path("evaluate", "evaluate_synthesis", "{hand}"),
    benchmark:
        benchmark_path("evaluate", "evaluate_synthesis", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=90,
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        workdir=job_workdir,
        config=evaluate_config_slice(),
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
        models_dir=job_eval_models_dir,
    shell:
        cli(
            "evaluate synthesis",
            seed_grasps="{input.seed}",
            objects_index="{input.index}",
            out="{output.results}",
            summary="{output.summary}",
            grasps="{output.grasps}",
            **eval_learning_curve_cli(),
        )


rule evaluate_report:
    input:
        summaries=get_evaluate_summaries,
    output:
        csv=report(
            work(paths.EVAL_SUMMARY_CSV),
            caption="../report/evaluate_results.rst",
            category="Evaluation",
            labels={"table": "results"},
        ),
        md=work(paths.EVAL_SUMMARY_MD),
    log:
        log_path("evaluate", "evaluate_report", "all"),
    benchmark:
        benchmark_path("evaluate", "evaluate_report", "all")
    conda:
        "../environments/conda.yaml"
    shell:
        cli(
            "evaluate report",
            summaries="{input.summaries}",
            csv="{output.csv}",
            md="{output.md}",
        )


rule evaluate:
    input:
        get_evaluate_targets,
