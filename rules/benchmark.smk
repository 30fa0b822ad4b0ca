# The benchmark (docs/benchmark.md): BC w. PointNet and DexSimple as a policy trained on a release's
# training demonstrations, evaluated closed-loop in the dexdata.envs environments per task, hand and
# split, and the data-scaling curve. Target `benchmark` (not part of `all`).


include: "benchmark_common.smk"


wildcard_constraints:
    task="lift|articulation",
    policy="bc_pointnet|dexsimple",
    fraction="[0-9.e-]+",


rule benchmark_observations:
    input:
        release=bench_release_input(),
    output:
        work(paths.BENCH_OBS),
    log:
        log_path("benchmark", "benchmark_observations", "{task}-{hand}"),
    benchmark:
        benchmark_path("benchmark", "benchmark_observations", "{task}-{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=60,
    params:
        release=bench_release(),
        num_points=config["benchmark"]["network"]["num_points"],
        split_seed=config["benchmark"]["split_seed"],
    shell:
        cli(
            "policy observations",
            task="{wildcards.task}",
            hand="{wildcards.hand}",
            out="{output}",
        )


rule benchmark_train:
    input:
        observations=work(paths.BENCH_OBS),
    output:
        model=work(paths.BENCH_MODEL),
        curves_csv=work(paths.BENCH_CURVES_CSV),
        curves_png=work(paths.BENCH_CURVES_PNG),
    log:
        log_path("benchmark", "benchmark_train", "{task}-{hand}-{policy}-{fraction}"),
    benchmark:
        benchmark_path(
            "benchmark", "benchmark_train", "{task}-{hand}-{policy}-{fraction}"
        )
    conda:
        "../environments/conda.yaml"
    threads: config["benchmark"]["train"]["threads"]
    resources:
        mem_mb=8000,
        runtime=120,
    params:
        release=bench_release(),
        network=bench_block("network"),
        train=bench_train(),
        seed=config["seed"],
    shell:
        cli(
            "policy train",
            observations="{input.observations}",
            task="{wildcards.task}",
            hand="{wildcards.hand}",
            policy="{wildcards.policy}",
            fraction="{wildcards.fraction}",
            threads="{threads}",
            out="{output.model}",
            curves_csv="{output.curves_csv}",
            curves_png="{output.curves_png}",
        )


rule benchmark_evaluate:
    input:
        model=work(paths.BENCH_MODEL),
    output:
        work(paths.BENCH_EPISODES),
    log:
        log_path("benchmark", "benchmark_evaluate", "{task}-{hand}-{policy}-{fraction}"),
    benchmark:
        benchmark_path(
            "benchmark", "benchmark_evaluate", "{task}-{hand}-{policy}-{fraction}"
        )
    conda:
        "../environments/conda.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
        gpu=bench_eval_gpus(),
    params:
        release=bench_release(),
        splits=config["benchmark"]["splits"],
        episodes=config["benchmark"]["episodes"],
        seed=config["seed"],
        split_seed=config["benchmark"]["split_seed"],
        temporal_decay=config["benchmark"]["temporal_decay"],
        backend=config["benchmark"]["backend"],
    shell:
        cli(
            "policy evaluate",
            model="{input.model}",
            task="{wildcards.task}",
            hand="{wildcards.hand}",
            threads="{threads}",
            out="{output}",
        )


rule benchmark_report:
    input:
        episodes=get_benchmark_episodes,
    output:
        results=work(paths.BENCH_RESULTS),
        md=work(paths.BENCH_RESULTS_MD),
        scaling_png=report(
            work(paths.BENCH_SCALING_PNG),
            caption="../report/benchmark_scaling.rst",
            category="Benchmark",
        ),
    log:
        log_path("benchmark", "benchmark_report", "all"),
    benchmark:
        benchmark_path("benchmark", "benchmark_report", "all")
    conda:
        "../environments/conda.yaml"
    shell:
        cli(
            "policy report",
            episodes="{input.episodes}",
            out="{output.results}",
            md="{output.md}",
            scaling_png="{output.scaling_png}",
        )


rule benchmark:
    input:
        get_benchmark_targets,
