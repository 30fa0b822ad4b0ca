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
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate seed-dataset",
            seed_grasps="{input.seed}",
            trajectories="{input.trajectories}",
            results="{input.results}",
            out="{output.dataset}",
            summary="{output.summary}",
        )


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
        mem_mb=job_mem_mb("train_dexsimple"),
        runtime=job_runtime("train_dexsimple"),
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        model=config["generate"]["model"],
        train=config["generate"]["train"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate train",
            round="{wildcards.round}",
            threads="{threads}",
            dataset="{input.dataset}",
            out="{output.checkpoint}",
            curves_csv="{output.curves_csv}",
            curves_png="{output.curves_png}",
        )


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
        mem_mb=job_mem_mb("propose"),
        runtime=job_runtime("propose"),
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        scene=config["grasp"]["scene"],
        scales=config["grasp"]["scales"],
        poses_per_scale=config["grasp"]["poses_per_scale"],
        max_dist_m=config["grasp"].get("max_dist_m", 1.0),
        scaling_ratio=config["generate"]["scaling_ratio"],
        max_proposals=config["generate"].get("max_proposals"),
        debias=config["generate"].get("debias", {}),
        post_opt=config["generate"]["post_opt"],
        keep=config["generate"]["keep"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate propose",
            round="{wildcards.round}",
            threads="{threads}",
            checkpoint="{input.checkpoint}",
            dataset="{input.dataset}",
            out="{output.proposals}",
            summary="{output.summary}",
        )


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
        mem_mb=job_mem_mb("plan_generated"),
        runtime=job_runtime("plan_generated"),
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_round_shard_object_dirs,
        scene=config["grasp"]["scene"],
        scales=config["grasp"]["scales"],
        poses_per_scale=config["grasp"]["poses_per_scale"],
        lift=config["trajectories"]["lift"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
        only_given_objects=True,
    shell:
        cli(
            "motion plan",
            seed_grasps="{input.proposals}",
            out="{output.trajectories}",
            summary="{output.summary}",
        )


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
        mem_mb=job_mem_mb("simulate_generated"),
        runtime=job_runtime("simulate_generated"),
        gpu=sim_gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_round_shard_object_dirs,
        rollout=config["simulate"]["rollout"],
        lift=config["simulate"]["lift"],
        sim=config["objects"]["sim"],
        backend=config["simulate"]["backend"],
        require=config["simulate"]["require"],
        engine_options=physics_engine_options(),
    shell:
        cli(
            "sim simulate",
            trajectories="{input.trajectories}",
            out="{output.results}",
            summary="{output.summary}",
        )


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
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        rebalance=config["generate"].get("rebalance", {}),
        seed=config["seed"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate merge",
            round="{wildcards.round}",
            previous="{input.previous}",
            proposals="{input.proposals}",
            trajectories="{input.trajectories}",
            results="{input.results}",
            out="{output.dataset}",
            summary="{output.summary}",
        )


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
        hand_dirs=job_hand_dirs,
        object_dirs=job_object_dirs,
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate summary",
            datasets="{input.datasets}",
            round_summaries="{input.round_summaries}",
            proposal_summaries="{input.proposal_summaries}",
            out="{output.summary}",
            csv="{output.csv}",
            report_dir="{output.report}",
            articulation_keys="{input.articulation_keys}",
            articulation_round_summaries="{input.articulation_round_summaries}",
            articulation_proposal_summaries="{input.articulation_proposal_summaries}",
        )


rule generate:
    input:
        get_generate_datasets(),
        get_articulation_rounds(),
        work(paths.GEN_SUMMARY),


# -- articulation rounds (docs/generate.md "Articulation rounds") -------------------------------
rule arti_seed_dataset:
    input:
        unpack(get_arti_seed_dataset_input),
    output:
        key_poses=work(paths.GEN_ARTI_SEED_KEYS),
        trajectories=work(paths.GEN_ARTI_SEED_TRAJ),
        results=work(paths.GEN_ARTI_SEED_SIM),
        summary=work(paths.GEN_ARTI_SEED_SUMMARY),
    log:
        log_path("generate", "arti_seed_dataset", "{hand}"),
    benchmark:
        benchmark_path("generate", "arti_seed_dataset", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        num_points=config["generate"]["articulation"]["num_points"],
        seed=config["seed"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate arti-seed-dataset",
            seed_grasps="{input.seed}",
            trajectories="{input.trajectories}",
            results="{input.results}",
            out="{output.key_poses} {output.trajectories} {output.results}",
            summary="{output.summary}",
        )


rule train_articulation:
    input:
        unpack(get_train_articulation_input),
    output:
        checkpoint=work(paths.GEN_ARTI_MODEL),
        curves_csv=work(paths.GEN_ARTI_CURVES_CSV),
        curves_png=work(paths.GEN_ARTI_CURVES_PNG),
    log:
        log_path("generate", "train_articulation", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "train_articulation", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        model=config["generate"]["model"],
        train=articulation_train_block(),
        num_points=config["generate"]["articulation"]["num_points"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate arti-train",
            round="{wildcards.round}",
            threads="{threads}",
            dataset="{input.dataset}",
            out="{output.checkpoint}",
            curves_csv="{output.curves_csv}",
            curves_png="{output.curves_png}",
        )


rule propose_articulation:
    input:
        unpack(get_propose_articulation_input),
    output:
        proposals=work(paths.GEN_ARTI_PROPOSALS),
        summary=work(paths.GEN_ARTI_PROPOSALS_SUMMARY),
    log:
        log_path("generate", "propose_articulation", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "propose_articulation", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        articulation=articulation_post_block(),
        scaling_ratio=config["generate"]["scaling_ratio"],
        block=config["generate"]["articulation"],
        debias=config["generate"].get("debias", {}),
        post_opt=articulation_post_opt_block(),
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate arti-propose",
            round="{wildcards.round}",
            threads="{threads}",
            checkpoint="{input.checkpoint}",
            dataset="{input.dataset}",
            out="{output.proposals}",
            summary="{output.summary}",
        )


rule plan_articulation_generated:
    input:
        unpack(get_plan_articulation_generated_input),
    output:
        trajectories=work(paths.GEN_ARTI_PROP_TRAJ),
        summary=work(paths.GEN_ARTI_PROP_TRAJ_SUMMARY),
    log:
        log_path("generate", "plan_articulation_generated", "{hand}/round-{round}"),
    benchmark:
        benchmark_path(
            "generate", "plan_articulation_generated", "{hand}/round-{round}"
        )
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        lift=config["trajectories"]["lift"],
        opening=config["articulation"]["opening"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "motion articulation",
            seed_grasps="{input.proposals}",
            out="{output.trajectories}",
            summary="{output.summary}",
        )


rule simulate_articulation_generated:
    input:
        unpack(get_simulate_articulation_generated_input),
    output:
        results=work(paths.GEN_ARTI_PROP_SIM),
        summary=work(paths.GEN_ARTI_PROP_SIM_SUMMARY),
    log:
        log_path("generate", "simulate_articulation_generated", "{hand}/round-{round}"),
    benchmark:
        benchmark_path(
            "generate", "simulate_articulation_generated", "{hand}/round-{round}"
        )
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        rollout=config["simulate"]["rollout"],
        sim=config["objects"]["sim"],
        backend=config["simulate"]["backend"],
        require=config["simulate"]["require"],
        engine_options=physics_engine_options(),
    shell:
        cli(
            "sim articulation",
            trajectories="{input.trajectories}",
            out="{output.results}",
            summary="{output.summary}",
        )


rule merge_articulation_round:
    input:
        unpack(get_merge_articulation_input),
    output:
        key_poses=work(paths.GEN_ARTI_KEYS),
        trajectories=work(paths.GEN_ARTI_TRAJ),
        results=work(paths.GEN_ARTI_SIM),
        summary=work(paths.GEN_ARTI_SUMMARY),
    log:
        log_path("generate", "merge_articulation_round", "{hand}/round-{round}"),
    benchmark:
        benchmark_path("generate", "merge_articulation_round", "{hand}/round-{round}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        num_points=config["generate"]["articulation"]["num_points"],
        max_per_object=config["generate"]["articulation"].get("max_per_object"),
        seed=config["seed"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "generate arti-merge",
            round="{wildcards.round}",
            previous="{input.previous}",
            proposals="{input.proposals}",
            trajectories="{input.trajectories}",
            results="{input.results}",
            out="{output.key_poses} {output.trajectories} {output.results}",
            summary="{output.summary}",
        )
