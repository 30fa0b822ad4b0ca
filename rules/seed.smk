# The seed stage: grasps optimised with warp energies, per hand and shard of objects.


rule seed_grasps:
    input:
        unpack(get_seed_grasps_input),
    output:
        grasps=work(paths.SEED_SHARD),
        summary=work(paths.SEED_SHARD_SUMMARY),
    log:
        log_path("seed", "seed_grasps", "{hand}/{shard}"),
    benchmark:
        benchmark_path("seed", "seed_grasps", "{hand}/{shard}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=job_mem_mb("seed_grasps"),
        runtime=job_runtime("seed_grasps"),
        gpu=gpus(),
    params:
        hand_dir=job_hand_dir,
        object_dirs=job_shard_object_dirs,
        grasp=seed_grasp_block(),
        seed=config["seed"],
        device=config["device"],
        kernel_cache=KERNEL_CACHE,
        workdir=job_workdir,
        sim=config["objects"]["sim"],
        backend=config["simulate"]["backend"],
        engine_options=physics_engine_options(with_require=False),
    shell:
        cli("seed seed", out="{output.grasps}", summary="{output.summary}")


rule seed_summary:
    input:
        get_seed_summaries(),
    output:
        report(
            work(paths.SEED_SUMMARY),
            caption="../report/seed_summary.rst",
            category="Seed grasps",
            labels={"table": "seed summary"},
        ),
    log:
        log_path("seed", "seed_summary", "all"),
    benchmark:
        benchmark_path("seed", "seed_summary", "all")
    conda:
        "../environments/conda.yaml"
    shell:
        cli("seed summary", summaries="{input}", out="{output}")


rule seed:
    input:
        get_seed_output(),
        work(paths.SEED_SUMMARY),
