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
        mem_mb=2000,
        runtime=10,
    params:
        args=get_simulate_lift_args,
    shell:
        "python -m dexdata.sim simulate {params.args} --trajectories {input.trajectories}"
        " --out {output.results} --summary {output.summary} > {log} 2>&1"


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
        "python -m dexdata.sim summary --summaries {input} --out {output} > {log} 2>&1"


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
        args=get_preview_args,
    shell:
        "python -m dexdata.sim preview {params.args} --trajectories {input.trajectories}"
        " --results {input.results} --out {output} > {log} 2>&1"


rule simulate:
    input:
        get_simulate_output(),
        get_articulation_results(),
        work(paths.SIM_SUMMARY),
        get_previews(),
