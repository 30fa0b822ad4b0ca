# The asset stage: objects (repair, scale, CoACD, point clouds, stable poses) and hands
# (kinematic model, collision spheres, contact candidates). Rules only map paths and config.


rule prepare_object:
    input:
        sources=get_prepare_object_input,
    output:
        directory(work(paths.OBJECT_PREPARED_DIR)),
    log:
        log_path("assets", "prepare_object", "{object_id}"),
    benchmark:
        benchmark_path("assets", "prepare_object", "{object_id}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_prepare_object_args,
    shell:
        "python -m dexdata.assets prepare {params.args} --out {output} > {log} 2>&1"


rule decompose_object:
    input:
        prepared=work(paths.OBJECT_PREPARED_DIR),
    output:
        directory(work(paths.OBJECT_COACD_DIR)),
    log:
        log_path("assets", "decompose_object", "{object_id}"),
    benchmark:
        benchmark_path("assets", "decompose_object", "{object_id}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        coacd=as_arg(config["objects"]["coacd"]),
        seed=config["seed"],
    shell:
        "python -m dexdata.assets decompose --prepared {input.prepared} --coacd {params.coacd}"
        " --seed {params.seed} --out {output} > {log} 2>&1"


rule sample_object_points:
    input:
        prepared=work(paths.OBJECT_PREPARED_DIR),
    output:
        directory(work(paths.OBJECT_POINTS_DIR)),
    log:
        log_path("assets", "sample_object_points", "{object_id}"),
    benchmark:
        benchmark_path("assets", "sample_object_points", "{object_id}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        points=as_arg(config["objects"]["point_cloud"]),
        seed=config["seed"],
    shell:
        "python -m dexdata.assets points --prepared {input.prepared} --points {params.points}"
        " --seed {params.seed} --out {output} > {log} 2>&1"


rule check_object_poses:
    input:
        prepared=work(paths.OBJECT_PREPARED_DIR),
        coacd=work(paths.OBJECT_COACD_DIR),
    output:
        directory(work(paths.OBJECT_STABLE_DIR)),
    log:
        log_path("assets", "check_object_poses", "{object_id}"),
    benchmark:
        benchmark_path("assets", "check_object_poses", "{object_id}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        scales=as_arg(config["objects"]["scales"]),
        stable=as_arg(config["objects"]["stable_poses"]),
        sim=as_arg(config["objects"]["sim"]),
    shell:
        "python -m dexdata.assets stable --prepared {input.prepared} --coacd-dir {input.coacd}"
        " --scales {params.scales} --stable {params.stable} --sim {params.sim}"
        " --out {output} > {log} 2>&1"


rule index_objects:
    input:
        get_index_objects_input,
    output:
        objects=work(paths.OBJECTS_INDEX),
        rejects=work(paths.OBJECT_REJECTS),
        poses=work(paths.STABLE_POSES),
    log:
        log_path("assets", "index_objects", "all"),
    benchmark:
        benchmark_path("assets", "index_objects", "all")
    conda:
        "../environments/conda.yaml"
    params:
        stable_dirs=get_index_objects_stable_dirs,
        scales=as_arg(config["objects"]["scales"]),
        test_fraction=config["objects"]["test_fraction"],
        density=config["objects"]["density_kg_m3"],
    shell:
        "python -m dexdata.assets index --stable-dirs {params.stable_dirs}"
        " --scales {params.scales} --test-fraction {params.test_fraction} --density {params.density}"
        " --objects-out {output.objects} --rejects-out {output.rejects} --poses-out {output.poses}"
        " > {log} 2>&1"


rule hand_model:
    input:
        # the description file itself, so that editing it reruns the hand
        description=get_hand_description,
    output:
        directory(work(paths.HAND_MODEL_DIR)),
    log:
        log_path("assets", "hand_model", "{hand}"),
    benchmark:
        benchmark_path("assets", "hand_model", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_hand_model_args,
    shell:
        "python -m dexdata.hands model {params.args} --out {output} > {log} 2>&1"


rule fit_hand_spheres:
    input:
        model=work(paths.HAND_MODEL_DIR),
    output:
        report(
            directory(work(paths.HAND_SPHERES_DIR)),
            patterns=["{figure}.png"],
            caption="../report/hand_spheres.rst",
            category="Assets",
            subcategory="Hands",
            labels={"hand": "{hand}", "figure": "collision spheres"},
        ),
    log:
        log_path("assets", "fit_hand_spheres", "{hand}"),
    benchmark:
        benchmark_path("assets", "fit_hand_spheres", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_hand_spheres_args,
    shell:
        "python -m dexdata.hands spheres --model-dir {input.model} {params.args} --out {output} > {log} 2>&1"


rule find_hand_contacts:
    input:
        model=work(paths.HAND_MODEL_DIR),
    output:
        directory(work(paths.HAND_CONTACTS_DIR)),
    log:
        log_path("assets", "find_hand_contacts", "{hand}"),
    benchmark:
        benchmark_path("assets", "find_hand_contacts", "{hand}")
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        args=get_hand_contacts_args,
    shell:
        "python -m dexdata.hands contacts --model-dir {input.model} {params.args} --out {output} > {log} 2>&1"


rule index_hands:
    input:
        unpack(get_index_hands_input),
    output:
        work(paths.HANDS_INDEX),
    log:
        log_path("assets", "index_hands", "all"),
    benchmark:
        benchmark_path("assets", "index_hands", "all")
    conda:
        "../environments/conda.yaml"
    params:
        args=get_index_hands_args,
    shell:
        "python -m dexdata.hands index {params.args} --model-dirs {input.models}"
        " --spheres-dirs {input.spheres} --contacts-dirs {input.contacts} --out {output} > {log} 2>&1"


rule assets:
    input:
        get_assets_output(),
