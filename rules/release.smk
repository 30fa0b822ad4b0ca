# The release: the accepted demonstrations of every task and hand, published as a versioned
# folder (docs/release.md). The outputs are a receipt and a copy of the release's report.html in
# the work folder; the release folder itself is written whole and never overwritten with other content.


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
        config=release_config(),
        kernel_cache=KERNEL_CACHE,
        licences=hand_licences(),
        root=release_root(),
        repo=str(workflow.basedir),
    shell:
        cli(
            "release build",
            lift_datasets="{input.lift}",
            articulation="{input.articulation}",
            objects_index="{input.index}",
            generate_summary="{input.summary}",
            out="{output.receipt}",
            out_report="{output.report}",
        )
