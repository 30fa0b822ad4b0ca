# The generate stage: rounds 1..R of DexSimple training, debiased proposals, post-optimisation,
# trajectories and the simulator filter, per hand (docs/generate.md).


rule seed_dataset:
    input:
        unpack(get_seed_dataset_input),
    output:
        dataset=work(paths.GEN_SEED_DATASET),
        summary=work(paths.GEN_SEED_DATASET_SUMMARY),
    log:
        log_path("generate", "seed_dataset", "{hand}"),
    benchmark:
        benchmark_path("generate", "seed_dataset", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        hand_dir=get_seed_dataset_hand_dir,
        objects=get_seed_dataset_object_dirs,
    shell:
        "python -m dexdata.generate seed-dataset --hand-dir {params.hand_dir}"
        " --seed-grasps {input.seed} --trajectories {input.trajectories}"
        " --results {input.results} --object-dirs {params.objects}"
        " --out {output.dataset} --summary {output.summary} > {log} 2>&1"


rule train_dexsimple:
    input:
        unpack(get_train_input),
    output:
        checkpoint=work(paths.GEN_MODEL),
        curves_csv=report(
            work(paths.GEN_CURVES_CSV),
            caption="../report/training_curves.rst",
            category="Generate",
            subcategory="DexSimple training",
            labels={"hand": "{hand}", "round": "{round}", "file": "table"},
        ),
        curves_png=report(
            work(paths.GEN_CURVES_PNG),
            caption="../report/training_curves.rst",
            category="Generate",
            subcategory="DexSimple training",
            labels={"hand": "{hand}", "round": "{round}", "file": "figure"},
        ),
    log:
        log_path("generate", "train_dexsimple", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "train_dexsimple", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
        gpu=gpus(),
    params:
        args=get_train_args,
    shell:
        "python -m dexdata.generate train {params.args} --threads {threads} --dataset {input.dataset}"
        " --out {output.checkpoint} --curves-csv {output.curves_csv}"
        " --curves-png {output.curves_png} > {log} 2>&1"


rule propose:
    input:
        unpack(get_propose_input),
    output:
        proposals=work(paths.GEN_PROPOSALS),
        summary=work(paths.GEN_PROPOSALS_SUMMARY),
    log:
        log_path("generate", "propose", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "propose", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        args=get_propose_args,
    shell:
        "python -m dexdata.generate propose {params.args} --threads {threads}"
        " --checkpoint {input.checkpoint}"
        " --dataset {input.dataset} --out {output.proposals}"
        " --summary {output.summary} > {log} 2>&1"


rule plan_generated:
    input:
        unpack(get_plan_generated_input),
    output:
        trajectories=work(paths.GEN_TRAJ),
        summary=work(paths.GEN_TRAJ_SUMMARY),
    log:
        log_path("generate", "plan_generated", "{hand}/round-{round}/{shard}"),
    benchmark:
        benchmark_path("generate", "plan_generated", "{hand}/round-{round}/{shard}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        args=get_plan_generated_args,
    shell:
        "python -m dexdata.motion plan {params.args} --seed-grasps {input.proposals}"
        " --out {output.trajectories} --summary {output.summary} > {log} 2>&1"


rule simulate_generated:
    input:
        unpack(get_simulate_generated_input),
    output:
        results=work(paths.GEN_SIM),
        summary=work(paths.GEN_SIM_SUMMARY),
    log:
        log_path("generate", "simulate_generated", "{hand}/round-{round}/{shard}"),
    benchmark:
        benchmark_path("generate", "simulate_generated", "{hand}/round-{round}/{shard}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_simulate_generated_args,
    shell:
        "python -m dexdata.sim simulate {params.args} --trajectories {input.trajectories}"
        " --out {output.results} --summary {output.summary} > {log} 2>&1"


rule merge_round:
    input:
        unpack(get_merge_input),
    output:
        dataset=work(paths.GEN_DATASET),
        summary=work(paths.GEN_DATASET_SUMMARY),
    log:
        log_path("generate", "merge_round", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "merge_round", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_merge_args,
    shell:
        "python -m dexdata.generate merge {params.args} --previous {input.previous}"
        " --proposals {input.proposals} --trajectories {input.trajectories}"
        " --results {input.results} --out {output.dataset}"
        " --summary {output.summary} > {log} 2>&1"


rule generate_summary:
    input:
        unpack(get_generate_summary_input),
    output:
        summary=work(paths.GEN_SUMMARY),
        csv=report(
            work(paths.GEN_SUMMARY_CSV),
            caption="../report/generate_summary.rst",
            category="Generate",
            subcategory="Rounds",
            labels={"table": "rounds"},
        ),
        report=report(
            directory(work(paths.GEN_REPORT_DIR)),
            patterns=["{hand}/{name}.png", "{hand}/{name}.csv"],
            caption="../report/generate_report.rst",
            category="Generate",
            subcategory="Debias report",
            labels={"hand": "{hand}", "file": "{name}"},
        ),
    log:
        log_path("generate", "generate_summary", "all"),
    benchmark:
        benchmark_path("generate", "generate_summary", "all")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_generate_summary_args,
    shell:
        "python -m dexdata.generate summary {params.args} --datasets {input.datasets}"
        " --round-summaries {input.round_summaries}"
        " --proposal-summaries {input.proposal_summaries} --out {output.summary}"
        " --csv {output.csv} --report-dir {output.report} > {log} 2>&1"


rule generate:
    input:
        get_generate_datasets(),
        work(paths.GEN_SUMMARY),
