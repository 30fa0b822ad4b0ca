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
        args=get_make_articulated_args,
    shell:
        "python -m dexdata.assets articulated {params.args} --out {output} > {log} 2>&1"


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
        args=get_seed_articulation_args,
    shell:
        "python -m dexdata.seed articulation {params.args} --out {output.grasps}"
        " --summary {output.summary} > {log} 2>&1"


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
        args=get_plan_articulation_args,
    shell:
        "python -m dexdata.motion articulation {params.args} --seed-grasps {input.seed}"
        " --out {output.trajectories} --summary {output.summary} > {log} 2>&1"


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
        mem_mb=2000,
        runtime=10,
    params:
        args=get_simulate_articulation_args,
    shell:
        "python -m dexdata.sim articulation {params.args} --trajectories {input.trajectories}"
        " --out {output.results} --summary {output.summary} > {log} 2>&1"
