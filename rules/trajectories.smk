# The trajectories stage: every seed grasp -> a lift demonstration, per hand and shard.


rule plan_trajectories:
    input:
        unpack(get_plan_trajectories_input),
    output:
        trajectories=work(paths.TRAJ_SHARD),
        summary=work(paths.TRAJ_SHARD_SUMMARY),
    log:
        log_path("trajectories", "plan_trajectories", "{hand}/{shard}"),
    benchmark:
        benchmark_path("trajectories", "plan_trajectories", "{hand}/{shard}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=job_mem_mb("plan_trajectories"),
        runtime=job_runtime("plan_trajectories"),
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_shard_object_dirs,
        scene=config["grasp"]["scene"],
        scales=config["grasp"]["scales"],
        poses_per_scale=config["grasp"]["poses_per_scale"],
        lift=config["trajectories"]["lift"],
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
        only_given_objects=False,
    shell:
        cli(
            "motion plan",
            seed_grasps="{input.seed}",
            out="{output.trajectories}",
            summary="{output.summary}",
        )


rule trajectories:
    input:
        get_trajectories_output(),
        get_articulation_trajectories(),
