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
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        args=get_plan_trajectories_args,
    shell:
        "python -m dexdata.motion plan {params.args} --seed-grasps {input.seed}"
        " --out {output.trajectories} --summary {output.summary} > {log} 2>&1"


rule trajectories:
    input:
        get_trajectories_output(),
        get_articulation_trajectories(),
