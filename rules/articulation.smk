# The articulation task: articulated objects, key poses on their moving part, opening trajectories.


rule make_articulated:
    input:
        get_make_articulated_input,
    output:
        directory(work(paths.ARTI_OBJECT_DIR)),
    log:
        log_path("assets", "make_articulated", "{arti_id}"),
    benchmark:
        benchmark_path("assets", "make_articulated", "{arti_id}")
    conda:
        "../environments/conda.yaml"
    params:
        family=articulated_family,
        partnet=articulated_partnet,
        joint=articulated_joint,
        target_extent_m=articulated_target_extent_m,
        seed=articulated_seed,
    shell:
        cli("assets articulated", out="{output}")


rule seed_articulation:
    input:
        unpack(get_seed_articulation_input),
    output:
        grasps=work(paths.ARTI_SEED),
        summary=work(paths.ARTI_SEED_SUMMARY),
    log:
        log_path("articulation", "seed_articulation", "{hand}"),
    benchmark:
        benchmark_path("articulation", "seed_articulation", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_articulated_dirs,
        articulation=articulation_seed_block(),
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli("seed articulation", out="{output.grasps}", summary="{output.summary}")


rule plan_articulation:
    input:
        unpack(get_plan_articulation_input),
    output:
        trajectories=work(paths.ARTI_TRAJ),
        summary=work(paths.ARTI_TRAJ_SUMMARY),
    log:
        log_path("articulation", "plan_articulation", "{hand}"),
    benchmark:
        benchmark_path("articulation", "plan_articulation", "{hand}")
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
            seed_grasps="{input.seed}",
            out="{output.trajectories}",
            summary="{output.summary}",
        )


rule simulate_articulation:
    input:
        unpack(get_simulate_articulation_input),
    output:
        results=work(paths.ARTI_SIM),
        summary=work(paths.ARTI_SIM_SUMMARY),
    log:
        log_path("articulation", "simulate_articulation", "{hand}"),
    benchmark:
        benchmark_path("articulation", "simulate_articulation", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=job_mem_mb("simulate_articulation"),
        runtime=job_runtime("simulate_articulation"),
        gpu=sim_gpus(),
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
