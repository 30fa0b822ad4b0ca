# The release: the accepted demonstrations of every task and hand, published as a versioned
# folder (docs/release.md). The outputs are a receipt and a copy of the release's report.html in
# the work folder; the release folder itself is written whole and never overwritten with other content.
# The resolved config the manifest records goes to the release job as a file (rule release_config),
# not on its shell line.


# the resolved config, kernel_cache apart, as one JSON file: its param is the whole config, so any
# config change reruns it and, through its output, the release (the release reruns on any key: its
# manifest records them all); a local rule (no job to submit, the file goes to storage like any output)
rule release_config:
    output:
        work(paths.RELEASE_CONFIG.format(**config["release"])),
    log:
        log_path(
            "release", "release_config", "{name}-{version}".format(**config["release"])
        ),
    localrule: True
    params:
        config=release_config(),
    run:
        written = write_resolved_config(params.config, output[0])
        with open(log[0], "w") as f:
            print(f"wrote {written}", file=f)


rule release:
    input:
        unpack(get_release_input),
    output:
        receipt=work(paths.RELEASE_RECEIPT.format(**config["release"])),
        report=report(
            work(paths.RELEASE_REPORT.format(**config["release"])),
            caption="../report/release.rst",
            category="Release",
        ),
    log:
        log_path("release", "release", "{name}-{version}".format(**config["release"])),
    benchmark:
        benchmark_path(
            "release", "release", "{name}-{version}".format(**config["release"])
        )
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        workdir=job_workdir,
        kernel_cache=KERNEL_CACHE,
        licences=hand_licences(),
        root=release_root(),
        repo=str(workflow.basedir),
    shell:
        cli(
            "release build",
            config="{input.config}",
            lift_datasets="{input.lift}",
            articulation="{input.articulation}",
            objects_index="{input.index}",
            generate_summary="{input.summary}",
            out="{output.receipt}",
            out_report="{output.report}",
        )
