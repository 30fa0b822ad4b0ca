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
        mem_mb=4000,
        runtime=10,
        gpu=gpus(),
    params:
        args=get_seed_grasps_args,
    shell:
        "python -m dexdata.seed seed {params.args} --out {output.grasps}"
        " --summary {output.summary} > {log} 2>&1"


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
        "python -m dexdata.seed summary --summaries {input} --out {output} > {log} 2>&1"


rule seed:
    input:
        get_seed_output(),
        work(paths.SEED_SUMMARY),
