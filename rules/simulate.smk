# The simulate stage: every trajectory replayed in SAPIEN and labelled, per hand and shard.


rule simulate_lift:
    input:
        unpack(get_simulate_lift_input),
    output:
        results=work(paths.SIM_SHARD),
        summary=work(paths.SIM_SHARD_SUMMARY),
    log:
        log_path("simulate", "simulate_lift", "{hand}/{shard}"),
    benchmark:
        benchmark_path("simulate", "simulate_lift", "{hand}/{shard}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=job_mem_mb("simulate_lift"),
        runtime=job_runtime("simulate_lift"),
        gpu=sim_gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_shard_object_dirs,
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


rule simulate_summary:
    input:
        get_simulate_summaries(),
        get_articulation_summaries(),
    output:
        report(
            work(paths.SIM_SUMMARY),
            caption="../report/simulate_summary.rst",
            category="Simulation",
            subcategory="Labels",
            labels={"table": "simulator labels"},
        ),
    log:
        log_path("simulate", "simulate_summary", "all"),
    benchmark:
        benchmark_path("simulate", "simulate_summary", "all")
    conda:
        "../environments/conda.yaml"
    shell:
        cli("sim summary", summaries="{input}", out="{output}")


rule preview_trajectories:
    input:
        unpack(get_preview_input),
    output:
        report(
            work(paths.SIM_PREVIEW),
            caption="../report/preview.rst",
            category="Simulation",
            subcategory="Previews",
            labels={"hand": "{hand}"},
        ),
    log:
        log_path("simulate", "preview_trajectories", "{hand}"),
    benchmark:
        benchmark_path("simulate", "preview_trajectories", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_object_dirs,
        scene=config["grasp"]["scene"],
        scales=config["grasp"]["scales"],
        poses_per_scale=config["grasp"]["poses_per_scale"],
        reach_frames=config["trajectories"]["lift"]["reach_frames"],
        preview_count=config["simulate"]["preview_count"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli(
            "sim preview",
            trajectories="{input.trajectories}",
            results="{input.results}",
            out="{output}",
        )


rule simulate:
    input:
        get_simulate_output(),
        get_articulation_results(),
        work(paths.SIM_SUMMARY),
        get_previews(),
