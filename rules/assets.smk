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
        mem_mb=job_mem_mb("prepare_object"),
        runtime=job_runtime("prepare_object"),
    params:
        spec=object_spec,
        repair=config["objects"]["repair"],
    shell:
        cli("assets prepare", out="{output}")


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
        mem_mb=job_mem_mb("decompose_object"),
        runtime=job_runtime("decompose_object"),
    params:
        coacd=config["objects"]["coacd"],
        seed=config["seed"],
    shell:
        cli("assets decompose", prepared="{input.prepared}", out="{output}")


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
        points=config["objects"]["point_cloud"],
        seed=config["seed"],
    shell:
        cli("assets points", prepared="{input.prepared}", out="{output}")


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
        mem_mb=job_mem_mb("check_object_poses"),
        runtime=job_runtime("check_object_poses"),
    params:
        scales=config["objects"]["scales"],
        stable=config["objects"]["stable_poses"],
        sim=config["objects"]["sim"],
        backend=config["simulate"]["backend"],
        engine_options=physics_engine_options(with_require=False),
    shell:
        cli(
            "assets stable",
            prepared="{input.prepared}",
            coacd_dir="{input.coacd}",
            out="{output}",
        )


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
        stable_dirs=job_stable_dirs,
        scales=config["objects"]["scales"],
        test_fraction=config["objects"]["test_fraction"],
        density=config["objects"]["density_kg_m3"],
        min_thickness=config["objects"]["min_thickness_m"],
        skipped=skipped_source_entries(),
        splits=forced_object_splits(),
    shell:
        cli(
            "assets index",
            objects_out="{output.objects}",
            rejects_out="{output.rejects}",
            poses_out="{output.poses}",
        )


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
        entry=hand_model_entry,
        base_dir=str(workflow.basedir),
    shell:
        cli("hands model", name="{wildcards.hand}", out="{output}")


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
        spheres=hand_spheres,
        seed=config["seed"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli("hands spheres", model_dir="{input.model}", out="{output}")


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
        contacts=config["hands"]["contacts"],
        seed=config["seed"],
        kernel_cache=KERNEL_CACHE,
    shell:
        cli("hands contacts", model_dir="{input.model}", out="{output}")


rule index_hands:
    input:
        unpack(get_index_hands_input),
    output:
        index=work(paths.HANDS_INDEX),
        rejects=work(paths.HAND_REJECTS),
    log:
        log_path("assets", "index_hands", "all"),
    benchmark:
        benchmark_path("assets", "index_hands", "all")
    conda:
        "../environments/conda.yaml"
    params:
        hands=HANDS,
        licenses=hand_licenses(),
        rejected=hand_rejects_rows(),
    shell:
        cli(
            "hands index",
            model_dirs="{input.models}",
            spheres_dirs="{input.spheres}",
            contacts_dirs="{input.contacts}",
            out="{output.index}",
            rejects_out="{output.rejects}",
        )


rule assets:
    input:
        get_assets_output(),
